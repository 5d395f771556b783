"""Section: the spheroid–spheroid contact solver's tolerance and iteration cap against the error
they leave and the time they take (contact.solver_tolerance, contact.solver_max_iterations).

Two measurements:
- bench-solver (bench/bench_solver.cpp): random overlapping pairs of equal spheroids, AR 0.1–4,
  overlaps 1e-4–5e-2 of the smaller semi-axis, solved cold (a contact's first step) and warm
  (one drum step later, warm-started from the previous midway point), at each tolerance and cap,
  against a reference solved at tolerance 1e-13: the relative overlap error, the normal and
  contact-point errors, mean iterations, fallbacks and ns per call.
- bench-drum: the R = 8 AR 2.5 drum of sim_skin (cached fill), the same steps at each tolerance:
  ms/step and the solver's mean iterations and fallbacks in the drum.
"""
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import sim_drums  # noqa: E402
from suite import BenchError, finish, fmt, md_table  # noqa: E402

TITLE = "Simulator: contact-solver tolerance and iteration cap against error and time"

DEFAULT_TOL, DEFAULT_CAP = 1e-8, 40
ACCURACY = 1e-9  # issue 3: the kernels agree with the brute-force reference to 1e-9
FULL = dict(ars=[0.1, 0.5, 2.5, 4.0], tols=[1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 1e-10, 1e-12],
            caps=[2, 3, 5, 10, 40], poses=4000, repeats=3,
            drum=dict(radius=8.0, n=None, warmup=40.0, steps=3000, repeats=3, tols=[1e-3, 1e-4, 1e-6, 1e-8, 1e-12]))
QUICK = dict(ars=[0.5, 2.5], tols=[1e-3, 1e-8], caps=[3, 40], poses=200, repeats=1,
             drum=dict(radius=5.0, n=160, warmup=1.0, steps=100, repeats=1, tols=[1e-4, 1e-8]))
DRUM_AR = 2.5


def kernel_runs(ctx, p):
    cmd = [ctx.binary("bench/bench-solver"), "--poses", str(p["poses"]), "--repeats", str(p["repeats"]),
           "--ar", *[f"{a:g}" for a in p["ars"]], "--tolerances", *[f"{t:g}" for t in p["tols"]],
           "--caps", *[str(c) for c in p["caps"]]]
    t = ctx.run_timed(cmd)
    rows = [json.loads(ln) for ln in t.stdout.splitlines() if ln.startswith("{")]
    if len(rows) != len(p["ars"]) * 2 * len(p["tols"]) * len(p["caps"]):
        raise BenchError(f"bench-solver printed {len(rows)} results, expected "
                         f"{len(p['ars']) * 2 * len(p['tols']) * len(p['caps'])}:\n{t.stderr[-2000:]}")
    ctx.progress(f"bench-solver: {len(rows)} settings in {t.seconds:.0f} s")
    return {(r["ar"], r["start"], r["tolerance"], r["cap"]): r for r in rows}


def drum_runs(ctx, d):
    sets = sim_drums.drum_sets(d["radius"], DRUM_AR, d["n"])
    runs = {}
    for k in range(d["repeats"]):  # interleaved: a slow spell of the machine hits every setting
        for tol in d["tols"]:
            r = sim_drums.time_drum(ctx, sets, d["steps"], d["warmup"], solver_tolerance=tol,
                                    label=f"AR {DRUM_AR:g} drum, tolerance {tol:g}, repeat {k + 1}")
            runs.setdefault(tol, []).append(r)
    out = {}
    for tol, rs in runs.items():
        best = dict(min(rs, key=lambda r: r["ms_per_step"]))
        times = sorted(r["ms_per_step"] for r in rs)
        best["spread"] = (times[len(times) // 2] - times[0]) / times[0]  # median against best: one slow spell does not dominate
        out[tol] = best
    return out


def run(ctx):
    p = QUICK if ctx.quick else FULL
    res = kernel_runs(ctx, p)
    drum = drum_runs(ctx, p["drum"])
    md = [f"`bench-solver`: {p['poses']} overlapping pairs of equal spheroids per AR (random orientations, overlap "
          "1e-4 to 5e-2 of the smaller semi-axis), each solved at every tolerance and cap against a reference at "
          "tolerance 1e-13. *Cold*: no warm start (a contact's first step). *Warm*: body B moved by 1e-3 in "
          "position and turned by 1e-3 rad (about one step of the drum's fastest grains), warm-started from the "
          "midway point before the move, as in every later step. The tolerance bounds Newton's last step "
          "relative to the bounding radius (where Newton converges quadratically the error left is about its square). Errors: overlap "
          "|δ − δ_ref|/δ_ref and |δ − δ_ref|/b (b: the smaller semi-axis), largest over the pairs; normal |n − n_ref| (rad), contact point (relative to the "
          f"bounding radius). Time: ns per call, the best of {p['repeats']} passes, one thread.\n"]
    rows = []
    for ar in p["ars"]:
        for start in ("warm", "cold"):
            for cap in p["caps"]:
                for tol in p["tols"]:
                    r = res[(ar, start, tol, cap)]
                    base = res[(ar, start, DEFAULT_TOL, DEFAULT_CAP)]["ns_per_call"] \
                        if (ar, start, DEFAULT_TOL, DEFAULT_CAP) in res else None
                    if cap != DEFAULT_CAP and tol != DEFAULT_TOL:
                        continue  # the table: the tolerance at the default cap, the cap at the default tolerance
                    rows.append([f"{ar:g}", start, f"{tol:g}", str(cap), fmt(r["ns_per_call"], 3),
                                 fmt(r["ns_per_call"] / base, 3) if base else "–", fmt(r["mean_iterations"], 3),
                                 f"{r['fallbacks']} / {r['failures']}", f"{r['max_rel_overlap_error']:.1e}",
                                 f"{r['max_overlap_error_of_semi_axis']:.1e}",
                                 f"{r['max_normal_error']:.1e}", f"{r['max_point_error']:.1e}"])
    md.append(md_table(["AR", "start", "tolerance", "cap", "ns/call", "relative to default", "mean iterations",
                        "fallbacks / failures", "overlap error", "overlap error / semi-axis", "normal error",
                        "point error"], rows))

    d = p["drum"]
    first = next(iter(drum.values()))
    md.append(f"\nThe drum: R = {d['radius']:g}, AR {DRUM_AR:g} ({first['n_bulk']} bulk particles, half spheres, "
              f"{first['n_wall']} wall spheres), filled and rotated {d['warmup']:g} time units once (cached), then "
              f"{d['steps']} steps from the same state at each tolerance (cap {DEFAULT_CAP}), Δt = t_c/50, "
              f"{ctx.threads} thread(s), the fastest of {d['repeats']} repeat(s).\n")
    base = drum.get(DEFAULT_TOL, first)["ms_per_step"]
    md.append(md_table(["tolerance", "ms/step", "relative to 1e-8", "spheroid pairs: mean iterations",
                        "fallbacks", "failures", "largest overlap (of the smallest semi-axis)", "median of repeats above best (%)"],
                       [[f"{t:g}" + (" (default)" if t == DEFAULT_TOL else ""), fmt(r["ms_per_step"]),
                         fmt(r["ms_per_step"] / base, 3), fmt(r["spheroid_pairs"]["mean_iterations"], 3),
                         str(r["spheroid_pairs"]["fallbacks"]), str(r["spheroid_pairs"]["failures"]),
                         fmt(r["max_overlap"], 3), fmt(100 * r["spread"], 2)] for t, r in sorted(drum.items())]))

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ar in p["ars"]:
        for start, ls in (("warm", "-"), ("cold", "--")):
            pts = [res[(ar, start, t, DEFAULT_CAP)] for t in p["tols"]]
            axes[0].loglog([max(r["max_rel_overlap_error"], 1e-17) for r in pts], [r["ns_per_call"] for r in pts],
                           "o" + ls, label=f"AR {ar:g} {start}")
            axes[1].semilogx(p["tols"], [r["mean_iterations"] for r in pts], "o" + ls, label=f"AR {ar:g} {start}")
    axes[0].set_xlabel("largest relative overlap error")
    axes[0].set_ylabel("ns per call (one thread)")
    axes[0].set_title(f"each point a tolerance, cap {DEFAULT_CAP}", fontsize=9)
    axes[1].axvline(DEFAULT_TOL, color="k", ls="--", lw=0.8)
    axes[1].set_xlabel("tolerance")
    axes[1].set_ylabel("mean Newton iterations")
    for ax in axes:
        ax.grid(True, alpha=0.3, which="both")
    axes[1].legend(fontsize=7, ncol=2)
    return finish(ctx, md, fig, "solver", "solver tolerance against error and time", verdict(ctx, p, res, drum))


def verdict(ctx, p, res, drum):
    """Which tolerance and cap the measurements support, in words."""
    starts = ("warm", "cold")
    worst = {t: max(res[(ar, s, t, DEFAULT_CAP)]["max_rel_overlap_error"] for ar in p["ars"] for s in starts)
             for t in p["tols"]}
    worst_abs = max(res[(ar, s, DEFAULT_TOL, DEFAULT_CAP)]["max_overlap_error_of_semi_axis"]
                    for ar in p["ars"] for s in starts) if DEFAULT_TOL in p["tols"] else float("nan")
    lines = ["\n**Which defaults this supports.**"]
    if DEFAULT_TOL in worst:
        lines.append(f" At the default tolerance {DEFAULT_TOL:g} the largest relative overlap error over every AR and "
                     f"start is {worst[DEFAULT_TOL]:.1e}; as an absolute error it is at most {worst_abs:.1e} of the "
                     "smaller semi-axis, round-off of the terms of order one that δ is the difference of, which the "
                     "smallest overlaps (1e-4 of the semi-axis) turn into a large relative error. Tighter tolerances "
                     "cannot remove it.")
    # The rule: the kernels are held to issue 3's accuracy, 1e-9 against the brute-force reference in
    # overlap (of the smaller semi-axis: a relative error is round-off for the smallest overlaps),
    # normal and contact point, at every AR and start and with no failure. Of the tolerances that
    # keep it, the loosest is the candidate; it replaces the default only if it makes the drum faster
    # by more than 5 % and more than the repeats' noise.
    def accurate(t):
        rs = [res[(ar, s, t, DEFAULT_CAP)] for ar in p["ars"] for s in starts]
        return all(r["max_overlap_error_of_semi_axis"] <= ACCURACY and r["max_normal_error"] <= ACCURACY
                   and r["max_point_error"] <= ACCURACY and r["failures"] == 0 for r in rs)
    ok = [t for t in p["tols"] if accurate(t)]
    loose = max(ok) if ok else None
    if loose is not None:
        lines.append(f" The loosest tolerance that keeps the kernels within {ACCURACY:g} of the reference in overlap "
                     f"(of the semi-axis), normal and contact point, at every AR and start (issue 3's accuracy), is "
                     f"{loose:g}.")
    else:
        lines.append(f" No tolerance keeps the kernels within {ACCURACY:g} of the reference at every AR and start.")
    if DEFAULT_TOL in drum:
        fastest = min(drum, key=lambda t: drum[t]["ms_per_step"])
        noise = max(r["spread"] for r in drum.values())
        lines.append(f" In the drum the fastest tolerance is {fastest:g}, "
                     f"{fmt(100 * (1 - drum[fastest]['ms_per_step'] / drum[DEFAULT_TOL]['ms_per_step']), 2)} % faster "
                     f"than the default (median of the repeats up to {fmt(100 * noise, 2)} % above their best).")
        gain = 1 - drum[loose]["ms_per_step"] / drum[DEFAULT_TOL]["ms_per_step"] if loose in drum else 0.0
        looser = loose is not None and loose > DEFAULT_TOL and gain > max(0.05, noise)
        ctx.decide("contact.solver_tolerance", f"{DEFAULT_TOL:g}", DEFAULT_TOL,
                   not looser and loose is not None and loose >= DEFAULT_TOL,
                   f"the loosest tolerance within {ACCURACY:g} of the reference (overlap of the semi-axis, normal, "
                   f"point; issue 3) is {loose:g}" + (f", {fmt(100 * gain, 2)} % faster in the drum than the default "
                                                      f"(repeats up to {fmt(100 * noise, 2)} % above their best)"
                                                      if loose in drum and loose != DEFAULT_TOL else "")
                   + f"; at the default the overlap error is {worst_abs:.1e} of the semi-axis (round-off)")
        if looser:
            lines.append(f" At {loose:g} the drum is {fmt(100 * gain, 2)} % faster: **a looser default tolerance "
                         f"({loose:g}) is worth considering.**")
        elif loose is not None and loose < DEFAULT_TOL:
            lines.append(f" **The default {DEFAULT_TOL:g} is looser than that accuracy allows.**")
        else:
            lines.append(" A tolerance as loose as that accuracy allows moves the drum's step by no more than 5 % or "
                         "the noise, and looser ones give up the kernels' accuracy for the rest: **the default "
                         f"contact.solver_tolerance = {DEFAULT_TOL:g} stands**.")
    calls = len(p["ars"]) * p["poses"]
    flat = DEFAULT_CAP
    for start in starts:
        by_cap = {c: (sum(res[(ar, start, DEFAULT_TOL, c)]["fallbacks"] for ar in p["ars"]),
                      max(res[(ar, start, DEFAULT_TOL, c)]["ns_per_call"] / res[(ar, start, DEFAULT_TOL, DEFAULT_CAP)]["ns_per_call"]
                          for ar in p["ars"]))
                  for c in p["caps"]}
        lines.append(f" {start.capitalize()} starts, fallbacks of {calls} solves by cap (largest cost relative to cap "
                     f"{DEFAULT_CAP}): " + ", ".join(f"{c}: {n} ({fmt(r, 2)}×)" for c, (n, r) in by_cap.items()) + ".")
        flat = max([min([c for c, (n, r) in by_cap.items() if r < 1.05] or [DEFAULT_CAP]), flat if start != starts[0] else 0])
    failures = sum(r["failures"] for r in res.values())
    ctx.decide("contact.solver_max_iterations", str(DEFAULT_CAP), DEFAULT_CAP, flat <= DEFAULT_CAP,
               f"from a cap of {flat} on a solve costs less than 5 % more than at {DEFAULT_CAP}, warm and cold; "
               f"smaller caps send solves to the slower fallback; {failures} failures at all settings")
    lines.append(f" A cap too small sends solves that Newton would finish to the bracketed fallback, which is "
                 f"slower ({failures} failures at all settings together); from a cap of {flat} on a solve costs less "
                 f"than 5 % more than at {DEFAULT_CAP}, for warm and cold starts alike: **the default "
                 f"contact.solver_max_iterations = {DEFAULT_CAP} stands**, with room to spare.")
    return "".join(lines) + "\n"
