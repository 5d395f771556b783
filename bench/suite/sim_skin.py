"""Section: the Verlet skin against the step's cost and the list builds (time.skin).

bench-drum on a drum of R = 8 at the paper's fill (569 bulk particles), AR 1 and AR 2.5, filled
once and cached (the AR 1 fill is shared with sim_timestep), then the same steps from the same
state at each skin. Each figure is the fastest of two repeats (the machine is shared). The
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
FULL = dict(skins=[0.05, 0.1, 0.15, 0.2, 0.3], radius=8.0, n=None, warmup=40.0, repeats=2,
            steps={1.0: 10000, 2.5: 3000})
QUICK = dict(skins=[0.05, 0.1, 0.3], radius=5.0, n=160, warmup=1.0, repeats=1, steps={1.0: 300, 2.5: 100})
ARS = [1.0, 2.5]


def run(ctx):
    p = QUICK if ctx.quick else FULL
    results = {}
    for ar in ARS:
        sets = sim_drums.drum_sets(p["radius"], ar, p["n"])
        for skin in p["skins"]:
            runs = [sim_drums.time_drum(ctx, sets, p["steps"][ar], p["warmup"], skin=skin,
                                        label=f"AR {ar:g}, skin {skin:g}, repeat {k + 1}") for k in range(p["repeats"])]
            results[(ar, skin)] = min(runs, key=lambda r: r["ms_per_step"])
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
                         fmt(1000.0 * r["neighbour_list_builds"] / r["steps"]), fmt(r["contacts"], 4), str(r["steps"])])
    md.append(md_table(["AR", "skin (d)", "ms/step", "relative to skin 0.1", "list builds per 1000 steps",
                        "contacts per step", "steps timed"], rows))

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ar in ARS:
        axes[0].plot(p["skins"], [results[(ar, s)]["ms_per_step"] for s in p["skins"]], "o-", label=f"AR {ar:g}")
        axes[1].plot(p["skins"], [1000.0 * results[(ar, s)]["neighbour_list_builds"] / results[(ar, s)]["steps"]
                                  for s in p["skins"]], "o-", label=f"AR {ar:g}")
    axes[0].set_ylabel(f"ms per step ({ctx.threads} thread)")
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
    md.append(verdict(p, results))
    return Section(markdown="\n".join(md) + "\n", figures=[fig_path])


def verdict(p, results):
    lines = ["\n**Which default this supports.**"]
    change = False
    for ar in ARS:
        if (ar, DEFAULT_SKIN) not in results:
            continue
        best = min(p["skins"], key=lambda s: results[(ar, s)]["ms_per_step"])
        t_def, t_best = results[(ar, DEFAULT_SKIN)]["ms_per_step"], results[(ar, best)]["ms_per_step"]
        gain = 1 - t_best / t_def
        lines.append(f" AR {ar:g}: the fastest skin is {best:g} ({fmt(t_best)} ms/step), "
                     f"{fmt(100 * gain, 2)} % faster than 0.1 ({fmt(t_def)} ms/step).")
        change |= gain > 0.05
    if change:
        lines.append(" A skin other than 0.1 saves more than 5 % of a step here: **a change of the default "
                     "time.skin is worth considering** (measured on a small drum, one thread; the paper drum's "
                     "lists are longer).")
    else:
        lines.append(" No skin saves more than 5 % of a step against 0.1 (within the machine's noise): "
                     "**the default time.skin = 0.1 stands**.")
    return "".join(lines) + "\n"
