"""Section: the simulator's time step against error and cost (Δt = t_c/10 … t_c/100).

Errors from bench-timestep (bench/bench_timestep.cpp): head-on collisions along principal axes
(the analytic e and t_c of the linear spring–dashpot hold), worst over six phases of the touch
within a step and over the pair type's orientations; the energy drift of elastic frictionless
gases (spheres; prolate + oblate spheroids + spheres). Cost from bench-drum: ms/step of a small
drum (R = 8 at the paper's fill, AR 1, filled once and cached) at each Δt, times the steps per
t_c (t_c/Δt). The drum may stop at a large Δt (the simulator's overlap guard): reported as such.
"""
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import sim_drums  # noqa: E402
from suite import BenchError, Section, fmt, md_table  # noqa: E402

TITLE = "Simulator: time step against error and cost"

DEFAULT_K = 50  # the default Δt = t_c/50
FULL = dict(fractions=[10, 20, 30, 50, 100], e=[0.1, 0.5], ar=[2.5, 0.1], gas_time=50.0,
            drum_radius=8.0, drum_n=None, warmup=40.0, drum_time=10.0)
QUICK = dict(fractions=[10, 50, 100], e=[0.1], ar=[2.5], gas_time=2.0,
             drum_radius=5.0, drum_n=160, warmup=1.0, drum_time=0.2)
PAIR_LABELS = [("sphere-sphere", 1.0, "sphere–sphere")]


def pair_columns(ars):
    cols = list(PAIR_LABELS)
    for ar in ars:
        cols += [("sphere-spheroid", ar, f"sphere–spheroid AR {ar:g}"), ("spheroid-spheroid", ar, f"spheroid–spheroid AR {ar:g}")]
    return cols


def measure_errors(ctx, p):
    cmd = [ctx.binary("bench/bench-timestep"), "--dt-fractions", *map(str, p["fractions"]), "--e", *map(str, p["e"]),
           "--ar", *map(str, p["ar"]), "--gas-time", str(p["gas_time"])]
    t = ctx.run_timed(cmd)
    recs = [json.loads(ln) for ln in t.stdout.splitlines() if ln.startswith("{")]
    coll = {(r["e"], r["dt_fraction"], r["pair"], r["ar"]): r for r in recs if r["kind"] == "collision"}
    gas = {(r["gas"], r["dt_fraction"]): r for r in recs if r["kind"] == "gas"}
    for r in recs:
        if r["kind"] == "oblique":
            gas[("oblique", r["dt_fraction"])] = r
    missing = [K for K in p["fractions"] if ("oblique", K) not in gas or ("spheres", K) not in gas]
    if missing:
        raise BenchError(f"bench-timestep gave no gas or oblique-impact result for t_c/{missing[0]}")
    ctx.progress(f"collisions, gases, oblique impacts: {len(recs)} measurements in {t.seconds:.1f} s")
    return coll, gas


def measure_cost(ctx, p):
    sets = sim_drums.drum_sets(p["drum_radius"], 1.0, p["drum_n"])
    cost = {}
    for K in p["fractions"]:
        steps = max(100, int(round(p["drum_time"] / (0.05 / K))))  # the same simulated time at every Δt
        cost[K] = sim_drums.failed_drum(ctx, sets, steps, p["warmup"], dt_fraction=K, label=f"drum at t_c/{K}")
    return cost


def worst_over_pairs(coll, e, K, cols, key):
    return max(coll[(e, K, pair, ar)][key] for pair, ar, _ in cols)


def run(ctx):
    p = QUICK if ctx.quick else FULL
    coll, gas = measure_errors(ctx, p)
    cost = measure_cost(ctx, p)
    cols = pair_columns(p["ar"])
    fractions = p["fractions"]
    ok = [K for K in fractions if "failed" not in cost[K]]
    if DEFAULT_K not in ok:
        raise BenchError(f"the drum failed at the default Δt = t_c/{DEFAULT_K}: {cost.get(DEFAULT_K)}")
    ms_per_tc = {K: cost[K]["ms_per_step"] * K for K in ok}
    drum = cost[DEFAULT_K]

    md = [f"Δt = t_c/K with t_c = 0.05. **Cost**: bench-drum on a drum of R = {p['drum_radius']:g} "
          f"({drum['n_bulk']} bulk spheres, {drum['n_wall']} wall spheres, AR 1, e = 0.1), filled once and cached, "
          f"{p['drum_time']:g} time units timed at each Δt from the same state, {ctx.threads} thread(s); "
          "cost per t_c = ms/step × t_c/Δt (what a fixed stretch of simulated time costs).\n"]
    rows = []
    for K in fractions:
        c = cost[K]
        if "failed" in c:
            rows.append([f"t_c/{K}", str(K), "stopped", "–", "–", "–"])
        else:
            rows.append([f"t_c/{K}" + (" (default)" if K == DEFAULT_K else ""), str(K), fmt(c["ms_per_step"]),
                         fmt(1000.0 * c["neighbour_list_builds"] / c["steps"]), fmt(c["max_overlap"]), fmt(ms_per_tc[K])])
    md.append(md_table(["Δt", "steps per t_c", "drum ms/step", "list builds per 1000 steps",
                        "largest overlap / smallest semi-axis", "cost (ms per t_c)"], rows))
    for K in fractions:
        if "failed" in cost[K]:
            md.append(f"\nAt t_c/{K} the drum stopped: {cost[K]['failed']}")

    for e in p["e"]:
        md.append(f"\n**Head-on collisions, e = {e:g}** (two free bodies of mass 1, approach speed 1.3, "
                  "principal axes on the line of centres; worst relative error over six phases of the touch "
                  "within a step and the orientations: sphere tip/side, tip–tip, side–side, tip–side). "
                  "Each cell: error in t_c / error in e.\n")
        rows = []
        for K in fractions:
            row = [f"t_c/{K}"]
            for pair, ar, _ in cols:
                r = coll[(e, K, pair, ar)]
                row.append(f"{fmt(r['err_tc'], 2)} / {fmt(r['err_e'], 2)}")
            rows.append(row)
        md.append(md_table(["Δt"] + [label for _, _, label in cols], rows))

    md.append(f"\n**Elastic frictionless gases** (periodic box 7³, 90 bodies at speed 1, e = 1, μ = 0): "
              f"worst |E/E0 − 1| over {p['gas_time']:g} time units (kinetic plus elastic energy, sampled every 0.1). "
              "**Oblique impacts**: worst |E_after/E_before − 1| of six oblique elastic frictionless impacts of two "
              "tilted prolate spheroids (AR 2.5, impact parameters 0–0.5, relative speed 2):\n")
    rows = []
    for K in fractions:
        s, d = gas[("spheres", K)], gas[("spheroids", K)]
        rows.append([f"t_c/{K}", fmt(s["worst_energy_error"], 2), fmt(d["worst_energy_error"], 2),
                     fmt(s["collisions_per_particle"], 3), str(d["kernel_failures"]),
                     fmt(gas[("oblique", K)]["worst_energy_error"], 2)])
    md.append(md_table(["Δt", "gas: 90 spheres", "gas: 30 prolate AR 2 + 30 oblate AR 0.5 + 30 spheres",
                        "collisions per body", "spheroid kernel failures", "oblique spheroid impacts"], rows))

    fig_path = plot(ctx, p, coll, gas, cols, ms_per_tc, ok)
    md.append(f"\n![error against cost]({fig_path})\n")
    if len(ok) < len(fractions):
        md.append("A time step at which the drum stopped has no cost and is left out of the plot (its errors are in "
                  "the tables).\n")
    md.append(verdict(ctx, p, coll, gas, cols, ms_per_tc, ok, cost))
    return Section(markdown="\n".join(md) + "\n", figures=[fig_path])


def plot(ctx, p, coll, gas, cols, ms_per_tc, ok):
    e = p["e"][0]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    for ax, key, name in ((axes[0], "err_e", f"error in e (e = {e:g})"), (axes[1], "err_tc", f"error in t_c (e = {e:g})")):
        for k, (pair, ar, label) in enumerate(cols):  # the pair types coincide: markers tell them apart
            ax.loglog([ms_per_tc[K] for K in ok], [coll[(e, K, pair, ar)][key] for K in ok], "os^vD"[k % 5] + "-",
                      label=label, alpha=0.7, ms=10 - 1.5 * k, fillstyle="none" if k else "full")
        ax.set_title(name + ", every pair type")
    for g, label in (("spheres", "sphere gas"), ("spheroids", "spheroid gas"), ("oblique", "oblique spheroid impacts")):
        axes[2].loglog([ms_per_tc[K] for K in ok], [gas[(g, K)]["worst_energy_error"] for K in ok], "s-", label=label)
    axes[2].set_title("elastic: worst |E/E0 − 1|")
    for ax in axes:
        ax.axvline(ms_per_tc[DEFAULT_K], color="k", ls="--", lw=0.8)
        ax.text(ms_per_tc[DEFAULT_K], ax.get_ylim()[0], f" t_c/{DEFAULT_K} (default)", rotation=90, va="bottom", fontsize=8)
        for K in ok:
            ax.annotate(f"/{K}", (ms_per_tc[K], ax.get_ylim()[1]), fontsize=7, ha="center", va="top")
        ax.set_xlabel(f"cost: drum ms per t_c ({ctx.threads} thread)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("relative error (worst)")
    fig.tight_layout()
    path = ctx.figure(fig, "error_cost")
    plt.close(fig)
    return path


def verdict(ctx, p, coll, gas, cols, ms_per_tc, ok, cost):
    """What the numbers say about the default Δt = t_c/50 (every figure from this run)."""
    e = min(p["e"])  # the strongest damping is the hardest case (the paper's e = 0.1)
    at = {K: max(worst_over_pairs(coll, e, K, cols, "err_e"), worst_over_pairs(coll, e, K, cols, "err_tc"))
          for K in p["fractions"]}
    fine = max(p["fractions"])
    gas_floor = min(gas[("spheroids", K)]["worst_energy_error"] for K in p["fractions"])
    impact = {K: gas[("oblique", K)]["worst_energy_error"] for K in p["fractions"]}
    e_err = worst_over_pairs(coll, e, DEFAULT_K, cols, "err_e")
    stopped = [K for K in p["fractions"] if "failed" in cost[K]]
    lines = ["\n**Which default this supports.** "
             f"At e = {e:g} the worst collision error (t_c or e, any pair type) is {fmt(at[DEFAULT_K], 2)} at "
             f"t_c/{DEFAULT_K} and {fmt(at[fine], 2)} at t_c/{fine}, for {fmt(ms_per_tc[fine] / ms_per_tc[DEFAULT_K], 2)}× "
             f"the cost (ratio of the errors {fmt(at[DEFAULT_K] / at[fine], 2)}; second order would give "
             f"{fmt((fine / DEFAULT_K) ** 2, 2)}). "
             f"Along principal axes every pair type shows the same error: the normal law is the same, only the geometry "
             f"differs. The spheroid gas's energy error ({fmt(gas_floor, 2)} at best) does not fall with Δt: it is the "
             f"contact definition's error at finite overlap (docs/contact-geometry.md), which a smaller Δt cannot remove."]
    if stopped:
        lines.append(f" The drum stopped at t_c/{', t_c/'.join(map(str, stopped))} (overlap guard): such steps are "
                     "not usable whatever their error.")
    lines.append(f" Oblique elastic spheroid impacts change the energy by up to {fmt(impact[DEFAULT_K], 2)} at "
                 f"t_c/{DEFAULT_K} and {fmt(impact[fine], 2)} at t_c/{fine}"
                 + (": nearly independent of Δt" if abs(impact[DEFAULT_K] / impact[fine] - 1) < 0.2 else "")
                 + f"; in e that is a relative error of about half ({fmt(impact[fine] / 2, 2)}).")
    stands = e_err < impact[fine] / 2
    ctx.decide("time.dt", f"t_c/{DEFAULT_K}", DEFAULT_K, stands,
               f"collisions at e = {e:g}: worst error in e or t_c {fmt(at[DEFAULT_K], 2)} at t_c/{DEFAULT_K}, "
               f"{fmt(at[fine], 2)} at t_c/{fine} for {fmt(ms_per_tc[fine] / ms_per_tc[DEFAULT_K], 2)}× the cost; "
               f"the oblique spheroid impacts' Δt-independent error in e, about {fmt(impact[fine] / 2, 2)}, is "
               f"{fmt(impact[fine] / 2 / e_err, 2)}× the time step's"
               + (f"; the drum stopped at t_c/{', t_c/'.join(map(str, stopped))}" if stopped else ""))
    if stands:
        lines.append(f" At t_c/{DEFAULT_K} the time step's error in e ({fmt(e_err, 2)}) is "
                     f"{fmt(impact[fine] / 2 / e_err, 2)}× below that Δt-independent error of the spheroid contact, so a "
                     f"smaller Δt buys little accuracy in spheroid flows for its cost: **the default Δt = t_c/{DEFAULT_K} "
                     f"stands**.")
    else:
        lines.append(f" At t_c/{DEFAULT_K} the time step's error in e ({fmt(e_err, 2)}) is not below the spheroid "
                     "contact's own error: a smaller default Δt would be worth considering.")
    # Issue 2's target: e and t_c to 1e-3 at e = 0.1; the coarsest measured step that holds it.
    holding = [K for K in sorted(p["fractions"]) if at[K] < 1e-3]
    if holding:
        lines.append(f" Issue 2's 1e-3 in e and t_c at e = {e:g}: the coarsest measured step that holds it is "
                     f"t_c/{holding[0]} ({fmt(at[holding[0]], 2)})"
                     + (f"; at the default, {fmt(at[DEFAULT_K], 2)}." if DEFAULT_K in holding else
                        "; the default does not."))
    else:
        lines.append(f" Issue 2's 1e-3 in e and t_c at e = {e:g} holds at none of the measured steps.")
    return "".join(lines) + "\n"
