"""Section: the Verlet skin against the step's cost and the list builds (time.skin).

bench-drum on a drum of R = 8 at the paper's fill (569 bulk particles), AR 1 and AR 2.5, filled
once and cached (the AR 1 fill is shared with sim_timestep), then the same steps from the same
state at each skin. Each figure is the fastest of three repeats, interleaved over the skins (the
machine is shared). The
contacts are the same whatever the skin (the list holds every touching pair), so only the cost
changes.
"""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import sim_drums  # noqa: E402
from suite import Section, fmt, md_table  # noqa: E402

TITLE = "Simulator: Verlet skin against cost"

DEFAULT_SKIN = 0.1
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
        for k in range(p["repeats"]):  # repeats interleaved: a slow spell of the machine hits every skin
            for skin in p["skins"]:
                runs.setdefault(skin, []).append(sim_drums.time_drum(
                    ctx, sets, p["steps"][ar], p["warmup"], skin=skin, label=f"AR {ar:g}, skin {skin:g}, repeat {k + 1}"))
        for skin in p["skins"]:
            results[(ar, skin)] = dict(min(runs[skin], key=lambda r: r["ms_per_step"]))
            times = [r["ms_per_step"] for r in runs[skin]]
            results[(ar, skin)]["spread"] = (max(times) - min(times)) / min(times)  # repeat-to-repeat noise
    first = results[(ARS[0], p["skins"][0])]
    md = [f"Drum of R = {p['radius']:g} ({first['n_bulk']} bulk particles, half spheres and half spheroids, "
          f"{first['n_wall']} wall spheres), filled and rotated {p['warmup']:g} time units once (cached), then the "
          f"same steps from the same state at each skin, Δt = t_c/50, {ctx.threads} thread(s); the fastest of "
          f"{p['repeats']} repeat(s). Skin in units of the sphere diameter d = 1; a list is rebuilt when a particle "
          "has moved more than skin/2 since the last build.\n"]
    rows = []
    for ar in ARS:
        base = results[(ar, DEFAULT_SKIN)]["ms_per_step"] if (ar, DEFAULT_SKIN) in results else None
        for skin in p["skins"]:
            r = results[(ar, skin)]
            rows.append([f"{ar:g}", f"{skin:g}" + (" (default)" if skin == DEFAULT_SKIN else ""), fmt(r["ms_per_step"]),
                         fmt(r["ms_per_step"] / base) if base else "–",
                         fmt(1000.0 * r["neighbour_list_builds"] / r["steps"]), fmt(r["contacts"], 4), str(r["steps"]),
                         fmt(100 * r["spread"], 2)])
    md.append(md_table(["AR", "skin (d)", "ms/step", "relative to skin 0.1", "list builds per 1000 steps",
                        "contacts per step", "steps timed", "spread of repeats (%)"], rows))

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ar in ARS:
        base = results[(ar, DEFAULT_SKIN)]["ms_per_step"]
        axes[0].errorbar(p["skins"], [results[(ar, s)]["ms_per_step"] / base for s in p["skins"]],
                         yerr=[results[(ar, s)]["spread"] * results[(ar, s)]["ms_per_step"] / base for s in p["skins"]],
                         fmt="o-", capsize=3, label=f"AR {ar:g} ({fmt(base)} ms/step at 0.1)")
        axes[1].plot(p["skins"], [1000.0 * results[(ar, s)]["neighbour_list_builds"] / results[(ar, s)]["steps"]
                                  for s in p["skins"]], "o-", label=f"AR {ar:g}")
    axes[0].set_ylabel(f"ms per step / ms per step at skin 0.1 ({ctx.threads} thread)")
    axes[0].set_title("bars: spread of the repeats", fontsize=9)
    axes[1].set_ylabel("list builds per 1000 steps")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.axvline(DEFAULT_SKIN, color="k", ls="--", lw=0.8)
        ax.set_xlabel("skin (d)")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig_path = ctx.figure(fig, "skin")
    plt.close(fig)
    md.append(f"\n![skin against cost]({fig_path})\n")
    md.append(verdict(ctx, p, results))
    return Section(markdown="\n".join(md) + "\n", figures=[fig_path])


def verdict(ctx, p, results):
    lines = ["\n**Which default this supports.**"]
    change, findings = [], []
    for ar in ARS:
        if (ar, DEFAULT_SKIN) not in results:
            continue
        best = min(p["skins"], key=lambda s: results[(ar, s)]["ms_per_step"])
        t_def, t_best = results[(ar, DEFAULT_SKIN)]["ms_per_step"], results[(ar, best)]["ms_per_step"]
        gain = 1 - t_best / t_def
        noise = max(results[(ar, s)]["spread"] for s in p["skins"])
        lines.append(f" AR {ar:g}: the fastest skin is {best:g} ({fmt(t_best)} ms/step), "
                     f"{fmt(100 * gain, 2)} % faster than 0.1 ({fmt(t_def)} ms/step); repeats spread by up to "
                     f"{fmt(100 * noise, 2)} %.")
        findings.append(f"AR {ar:g}: fastest skin {best:g}, {fmt(100 * gain, 2)} % faster than {DEFAULT_SKIN:g} "
                        f"(repeats spread {fmt(100 * noise, 2)} %)")
        if gain > max(0.05, noise):
            change.append(f"AR {ar:g}: {best:g}")
    ctx.decide("time.skin", f"{DEFAULT_SKIN:g}", DEFAULT_SKIN, not change,
               "; ".join(findings) + ("; a change saves more than 5 % and the noise" if change else
                                      "; no other skin saves more than 5 % beyond the noise"))
    if change:
        lines.append(f" A skin other than 0.1 saves more than 5 % of a step and more than the noise "
                     f"({'; '.join(change)}): **a change of the default time.skin is worth considering** (measured on "
                     "a small drum, one thread; to be confirmed on the paper drum).")
    else:
        lines.append(" No skin saves more than 5 % of a step against 0.1 beyond the repeats' spread: "
                     "**the default time.skin = 0.1 stands**.")
    return "".join(lines) + "\n"
