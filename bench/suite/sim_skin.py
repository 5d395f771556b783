"""Section: the neighbour list's skin and rebuild policy against the step's cost and the list
builds (time.skin, time.rebuild).

bench-drum on a drum of R = 8 at the paper's fill (569 bulk particles), AR 1 and AR 2.5, filled
once and cached (the AR 1 fill is shared with sim_timestep), then the same steps from the same
state at each skin and each rebuild policy (half_skin: rebuild once any particle has moved skin/2;
two_largest: once the two largest displacements add up to the skin). Each figure is the fastest
of three repeats, interleaved over the settings (the machine is shared). The contacts are the
same whatever the skin and the policy (the list holds every touching pair; the test
Drum.RebuildPoliciesKeepEveryTouchingPair shows the trajectories bit-identical), so only the cost
changes.
"""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import sim_drums  # noqa: E402
from suite import Section, fmt, md_table  # noqa: E402

TITLE = "Simulator: Verlet skin and list rebuild policy against cost"

DEFAULT_SKIN = 0.1
DEFAULT_POLICY = "half_skin"
POLICIES = ["half_skin", "two_largest"]
FULL = dict(skins=[0.05, 0.1, 0.15, 0.2, 0.3], radius=8.0, n=None, warmup=40.0, repeats=3,
            steps={1.0: 10000, 2.5: 3000})
QUICK = dict(skins=[0.05, 0.1, 0.3], radius=5.0, n=160, warmup=1.0, repeats=1, steps={1.0: 300, 2.5: 100})
ARS = [1.0, 2.5]


def run(ctx):
    p = QUICK if ctx.quick else FULL
    results = {}
    for ar in ARS:
        sets = sim_drums.drum_sets(p["radius"], ar, p["n"])
        runs = {}
        for k in range(p["repeats"]):  # repeats interleaved: a slow spell of the machine hits every setting
            for skin in p["skins"]:
                for pol in POLICIES:
                    runs.setdefault((skin, pol), []).append(sim_drums.time_drum(
                        ctx, sets, p["steps"][ar], p["warmup"], skin=skin, rebuild=pol,
                        label=f"AR {ar:g}, skin {skin:g}, {pol}, repeat {k + 1}"))
        for key, rs in runs.items():
            results[(ar,) + key] = dict(min(rs, key=lambda r: r["ms_per_step"]))
            times = [r["ms_per_step"] for r in rs]
            results[(ar,) + key]["spread"] = (max(times) - min(times)) / min(times)  # repeat-to-repeat noise
    first = results[(ARS[0], p["skins"][0], DEFAULT_POLICY)]
    md = [f"Drum of R = {p['radius']:g} ({first['n_bulk']} bulk particles, half spheres and half spheroids, "
          f"{first['n_wall']} wall spheres), filled and rotated {p['warmup']:g} time units once (cached), then the "
          f"same steps from the same state at each skin, Δt = t_c/50, {ctx.threads} thread(s); the fastest of "
          f"{p['repeats']} repeat(s). Skin in units of the sphere diameter d = 1; a list is rebuilt when a particle "
          "has moved more than skin/2 since the last build.\n"]
    rows = []
    for ar in ARS:
        base = results[(ar, DEFAULT_SKIN, DEFAULT_POLICY)]["ms_per_step"]
        for skin in p["skins"]:
            for pol in POLICIES:
                r = results[(ar, skin, pol)]
                default = skin == DEFAULT_SKIN and pol == DEFAULT_POLICY
                rows.append([f"{ar:g}", f"{skin:g}", pol + (" (default)" if default else ""), fmt(r["ms_per_step"]),
                             fmt(r["ms_per_step"] / base), fmt(1000.0 * r["neighbour_list_builds"] / r["steps"]),
                             fmt(r["contacts"], 4), str(r["steps"]), fmt(100 * r["spread"], 2)])
    md.append(md_table(["AR", "skin (d)", "rebuild", "ms/step", f"relative to the default ({DEFAULT_SKIN:g}, {DEFAULT_POLICY})",
                        "list builds per 1000 steps", "contacts per step", "steps timed", "spread of repeats (%)"], rows))

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ar in ARS:
        base = results[(ar, DEFAULT_SKIN, DEFAULT_POLICY)]["ms_per_step"]
        for pol, ls in zip(POLICIES, ("o-", "s--")):
            rs = [results[(ar, s, pol)] for s in p["skins"]]
            axes[0].errorbar(p["skins"], [r["ms_per_step"] / base for r in rs],
                             yerr=[r["spread"] * r["ms_per_step"] / base for r in rs], fmt=ls, capsize=3,
                             label=f"AR {ar:g}, {pol}" + (f" ({fmt(base)} ms/step at the default)" if pol == DEFAULT_POLICY else ""))
            axes[1].plot(p["skins"], [1000.0 * r["neighbour_list_builds"] / r["steps"] for r in rs], ls,
                         label=f"AR {ar:g}, {pol}")
    axes[0].set_ylabel(f"ms per step / ms per step at the default ({ctx.threads} thread)")
    axes[0].set_title("bars: spread of the repeats", fontsize=9)
    axes[1].set_ylabel("list builds per 1000 steps")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.axvline(DEFAULT_SKIN, color="k", ls="--", lw=0.8)
        ax.set_xlabel("skin (d)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig_path = ctx.figure(fig, "skin")
    plt.close(fig)
    md.append(f"\n![skin against cost]({fig_path})\n")
    md.append(verdict(ctx, p, results))
    return Section(markdown="\n".join(md) + "\n", figures=[fig_path])


def verdict(ctx, p, results):
    """The fastest (skin, policy) per AR against the default, and the noise of the repeats."""
    lines = ["\n**Which default this supports.**"]
    change, findings = [], []
    for ar in ARS:
        keys = [(s, pol) for s in p["skins"] for pol in POLICIES]
        best = min(keys, key=lambda k: results[(ar,) + k]["ms_per_step"])
        t_def = results[(ar, DEFAULT_SKIN, DEFAULT_POLICY)]["ms_per_step"]
        t_best = results[(ar,) + best]["ms_per_step"]
        gain = 1 - t_best / t_def
        noise = max(results[(ar,) + k]["spread"] for k in keys)
        policy_gain = {s: 1 - results[(ar, s, "two_largest")]["ms_per_step"] / results[(ar, s, "half_skin")]["ms_per_step"]
                       for s in p["skins"]}
        fewer = {s: 1 - results[(ar, s, "two_largest")]["neighbour_list_builds"]
                 / max(results[(ar, s, "half_skin")]["neighbour_list_builds"], 1) for s in p["skins"]}
        lines.append(f" AR {ar:g}: the fastest setting is skin {best[0]:g} with {best[1]} ({fmt(t_best)} ms/step), "
                     f"{fmt(100 * gain, 2)} % faster than the default ({fmt(t_def)} ms/step); repeats spread by up to "
                     f"{fmt(100 * noise, 2)} %. two_largest against half_skin at the same skin: "
                     + ", ".join(f"{fmt(100 * fewer[s], 2)} % fewer builds, {fmt(100 * policy_gain[s], 2)} % of the step"
                                 f" at {s:g}" for s in p["skins"]) + ".")
        findings.append(f"AR {ar:g}: fastest skin {best[0]:g} with {best[1]}, {fmt(100 * gain, 2)} % faster than the "
                        f"default (repeats spread {fmt(100 * noise, 2)} %)")
        if gain > max(0.05, noise):
            change.append((ar, best, gain))
    skins = {b[0] for _, b, _ in change}
    pols = {b[1] for _, b, _ in change}
    ctx.decide("time.skin", f"{DEFAULT_SKIN:g}", DEFAULT_SKIN, DEFAULT_SKIN in skins or not change,
               "; ".join(findings))
    ctx.decide("time.rebuild", f'"{DEFAULT_POLICY}"', DEFAULT_POLICY, DEFAULT_POLICY in pols or not change,
               "; ".join(findings))
    if change:
        lines.append(" Another setting saves more than 5 % of a step and more than the noise ("
                     + "; ".join(f"AR {ar:g}: skin {b[0]:g}, {b[1]}, {fmt(100 * g, 2)} %" for ar, b, g in change)
                     + "): **a change of the default is worth considering** (measured on a small drum, one thread).")
    else:
        lines.append(f" No setting saves more than 5 % of a step against the default beyond the repeats' spread: "
                     f"**the defaults time.skin = {DEFAULT_SKIN:g} and time.rebuild = \"{DEFAULT_POLICY}\" stand**.")
    return "".join(lines) + "\n"
