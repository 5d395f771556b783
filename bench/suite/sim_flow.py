"""Section: the time step against the drum's flow — the flowing layer's velocity profile and the
free surface's angle, against a Δt = t_c/200 reference.

bench-drum (bench/bench_drum.cpp) runs the R = 8 drum at the paper's fill (the fill of sim_skin,
cached) for the same time window from the same filled, rotating state at each Δt = t_c/K and
writes its frames (--trajectory); tumbler-cg coarse-grains the bulk solid fraction and velocity
over the window; from those fields:
  surface angle  the line fitted to the free surface (where the solid fraction is half its median
                 in the bed) over the middle half of the drum, |x| < R/2;
  profile        the downslope velocity u·t (t along the fitted surface) on the line through the
                 surface point above the drum's axis, normal to the surface, from the surface to
                 R/2 deep; the flowing layer's thickness is the depth where u·t changes sign.
Errors against the reference (K = 200): surface angle (degrees), profile RMS relative to the
reference's surface speed, thickness. The runs diverge grain by grain within a few collisions
(the flow is chaotic), so only time averages can be compared, and they carry sampling noise: the
noise of a comparison is estimated from the two halves of the reference's window (their
difference over √2; see noise()).
"""
import math
import os

import h5py
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import sim_drums  # noqa: E402
from suite import BenchError, finish, fmt, md_table  # noqa: E402

TITLE = "Simulator: time step against the drum's flowing layer and surface angle"

TC = 0.05  # the built-in drum's collision time (contact.collision_time)
REFERENCE = 200
DEFAULT_K = 50  # the default Δt = t_c/50
FULL = dict(ars=[1.0, 2.5], fractions=[10, 20, 30, 50, 100, REFERENCE], radius=8.0, n=None, warmup=40.0,
            window=40.0, frame=0.1, grid=40)
QUICK = dict(ars=[1.0], fractions=[20, 50, REFERENCE], radius=5.0, n=160, warmup=1.0, window=1.0, frame=0.05,
             grid=20)


def simulate(ctx, p, ar, k):
    """Run the window at dt = t_c/k from the cached fill; the trajectory's path and bench-drum's JSON,
    or {'failed': message} when the stability guard stopped it."""
    scratch = os.path.join(ctx.cache, "sim_flow", "scratch")
    os.makedirs(scratch, exist_ok=True)
    traj = os.path.join(scratch, f"AR{ar:g}-K{k}.h5")
    steps = int(round(p["window"] * k / TC))
    sets = sim_drums.drum_sets(p["radius"], ar, p["n"])
    r = sim_drums.failed_drum(ctx, sets, steps, p["warmup"], dt_fraction=k, trajectory=traj,
                              frame_interval=p["frame"], label=f"AR {ar:g}, dt = t_c/{k}, {steps} steps")
    return traj, r


def coarse_grain(ctx, p, traj, t0, t1, tag):
    out = os.path.join(ctx.cache, "sim_flow", "scratch", tag)
    ctx.run_timed([ctx.cg, traj, "-o", out, "-q", "-j", str(ctx.threads), "--set", "fields=velocity,solid_fraction",
                   "--set", f"grid.nx={p['grid']}", "--set", f"grid.nz={p['grid']}",
                   "--set", f"window.t_start={t0!r}", "--set", f"window.t_end={t1!r}"])
    path = os.path.join(out, "fields.h5")
    with h5py.File(path, "r") as f:
        for need in ("/grid/x", "/grid/z", "/fields/bulk/velocity", "/fields/bulk/solid_fraction"):
            if need not in f:
                raise BenchError(f"{path}: missing {need} (docs/fields-format.md)")
        return dict(x=f["/grid/x"][()], z=f["/grid/z"][()], u=f["/fields/bulk/velocity"][()],
                    s=f["/fields/bulk/solid_fraction"][()], frames=int(f["/cg"].attrs["frames"]))


def bilinear(x, z, field, px, pz):
    """field[nz, nx] at (px, pz) on the cell-centre grid (NaN outside)."""
    fx = (px - x[0]) / (x[1] - x[0])
    fz = (pz - z[0]) / (z[1] - z[0])
    i, k = int(math.floor(fx)), int(math.floor(fz))
    if i < 0 or k < 0 or i + 1 >= len(x) or k + 1 >= len(z):
        return float("nan")
    a, b = fx - i, fz - k
    return ((1 - a) * (1 - b) * field[k, i] + a * (1 - b) * field[k, i + 1]
            + (1 - a) * b * field[k + 1, i] + a * b * field[k + 1, i + 1])


def flow_measures(fields, radius):
    """Surface angle (degrees), profile (depths, u·t) and the flowing layer's thickness."""
    x, z, s, u = fields["x"], fields["z"], np.nan_to_num(fields["s"]), fields["u"]
    s_bed = float(np.median(s[s > 0.3 * s.max()]))
    xs, zs = [], []
    for i, xi in enumerate(x):
        if abs(xi) > radius / 2:
            continue
        col = s[:, i]
        above = np.nonzero(col >= 0.5 * s_bed)[0]
        if len(above) == 0 or above[-1] + 1 >= len(z):
            continue
        k = above[-1]  # the topmost point of the bed in this column; the crossing is between k and k+1
        f = (col[k] - 0.5 * s_bed) / (col[k] - col[k + 1])
        xs.append(xi)
        zs.append(z[k] + f * (z[k + 1] - z[k]))
    if len(xs) < 3:
        raise BenchError("no free surface found in the solid-fraction field (fewer than 3 columns)")
    slope, intercept = np.polyfit(xs, zs, 1)
    theta = math.atan(slope)
    t = np.array([math.cos(theta), math.sin(theta)])  # along the surface
    inward = np.array([math.sin(theta), -math.cos(theta)])  # into the bed
    ux, uz = u[..., 0], u[..., 2]
    depths = np.linspace(0.0, radius / 2, 41)
    prof = []
    for h in depths:
        px, pz = h * inward[0], intercept + h * inward[1]
        prof.append(t[0] * bilinear(x, z, ux, px, pz) + t[1] * bilinear(x, z, uz, px, pz))
    prof = np.array(prof)
    if np.nanmean(prof[:5]) < 0:  # downslope positive, whichever way the drum turns
        prof = -prof
    thickness = float("nan")
    for a in range(1, len(prof)):
        if prof[a - 1] > 0 >= prof[a]:
            thickness = depths[a - 1] + prof[a - 1] / (prof[a - 1] - prof[a]) * (depths[a] - depths[a - 1])
            break
    return dict(angle=abs(math.degrees(theta)), depths=depths, profile=prof, thickness=thickness,
                surface_speed=float(prof[0]))


def thickness(h):
    return fmt(h, 3) if math.isfinite(h) else "no sign change within R/2"


def compare(m, ref):
    scale = abs(ref["surface_speed"])
    diff = m["profile"] - ref["profile"]
    ok = np.isfinite(diff)
    return dict(angle=m["angle"] - ref["angle"],
                profile=float(np.sqrt(np.mean(diff[ok] ** 2)) / scale) if ok.any() else float("nan"),
                thickness=m["thickness"] - ref["thickness"],
                surface=(m["surface_speed"] - ref["surface_speed"]) / scale)


def noise(ctx, p, traj, r, radius, ar):
    """Two halves of the reference window compared with each other. Each half's sampling error is
    √2 times the whole window's; a comparison of two whole windows (a run against the reference,
    independent noise) has √2 times one window's: so the expected difference between two runs
    that differ only by noise is the halves' difference divided by √2."""
    t0, t1 = r["trajectory"]["first_time"], r["trajectory"]["last_time"]
    mid = 0.5 * (t0 + t1)
    a = flow_measures(coarse_grain(ctx, p, traj, t0, mid, f"AR{ar:g}-ref-first"), radius)
    b = flow_measures(coarse_grain(ctx, p, traj, mid, t1, f"AR{ar:g}-ref-second"), radius)
    c = compare(a, b)
    return {key: abs(v) / math.sqrt(2) for key, v in c.items()}


def run(ctx):
    p = QUICK if ctx.quick else FULL
    results, noises = {}, {}
    for ar in p["ars"]:
        for k in p["fractions"]:
            traj, r = simulate(ctx, p, ar, k)
            if "failed" in r:
                results[(ar, k)] = r
                continue
            fields = coarse_grain(ctx, p, traj, r["trajectory"]["first_time"], r["trajectory"]["last_time"],
                                  f"AR{ar:g}-K{k}")
            results[(ar, k)] = dict(r, **flow_measures(fields, p["radius"]), frames=fields["frames"])
            if k == REFERENCE:
                noises[ar] = noise(ctx, p, traj, r, p["radius"], ar)
        if "failed" in results[(ar, REFERENCE)]:
            raise BenchError(f"the reference run (AR {ar:g}, t_c/{REFERENCE}) failed: {results[(ar, REFERENCE)]['failed']}")

    first = results[(p["ars"][0], REFERENCE)]
    md = [f"Drum of R = {p['radius']:g} at the paper's fill ({first['n_bulk']} bulk particles, half spheres and half "
          f"spheroids of the AR given, {first['n_wall']} wall spheres), filled and rotated {p['warmup']:g} time units "
          f"once (cached; the full run shares the fill with the skin section), then {p['window']:g} time units from that state at each Δt, "
          f"a frame every {p['frame']:g} ({first['frames']} frames), {ctx.threads} thread(s). tumbler-cg: bulk solid "
          f"fraction and velocity, {p['grid']} × {p['grid']} grid over [−R, R]², Lucy c = 1. Surface angle: the "
          "line fitted to the free surface (half the bed's solid fraction) over |x| < R/2. Profile: the downslope "
          "velocity u·t on the normal to the surface through the point above the axis, 0 to R/2 deep; error = its "
          "RMS difference from the reference relative to the reference's surface speed. Thickness: the depth at "
          "which u·t changes sign. Cost: ms per simulated time unit (ms/step × steps per unit).\n"]
    rows = []
    for ar in p["ars"]:
        ref = results[(ar, REFERENCE)]
        nz = noises[ar]
        for k in p["fractions"]:
            r = results[(ar, k)]
            if "failed" in r:
                rows.append([f"{ar:g}", f"t_c/{k}", "stopped", "–", "–", "–", "–", "–", r["failed"][:90] + "…"])
                continue
            c = compare(r, ref)
            cost = r["ms_per_step"] * k / TC
            rows.append([f"{ar:g}", f"t_c/{k}" + (" (reference)" if k == REFERENCE else ""), fmt(cost),
                         fmt(r["angle"], 4), fmt(c["angle"], 2) if k != REFERENCE else "–",
                         fmt(c["profile"], 2) if k != REFERENCE else "–", thickness(r["thickness"]),
                         fmt(r["surface_speed"], 3), "" if k != REFERENCE else
                         f"noise: angle {fmt(nz['angle'], 2)}°, profile {fmt(nz['profile'], 2)}, thickness "
                         f"{fmt(nz['thickness'], 2)}"])
    md.append(md_table(["AR", "Δt", "ms per time unit", "surface angle (°)", "angle error (°)", "profile error",
                        "thickness (d)", "surface speed", "note"], rows))
    md.append("\nThe noise line gives the difference expected between two runs that differ only by sampling "
              "(from the two halves of the reference window, divided by √2); an error within it is not "
              "resolved by this window.\n")

    fig, axes = plt.subplots(1, len(p["ars"]) + 1, figsize=(5 * (len(p["ars"]) + 1), 4.2))
    for a_i, ar in enumerate(p["ars"]):
        ax = axes[a_i]
        for k in p["fractions"]:
            r = results[(ar, k)]
            if "failed" not in r:
                ax.plot(r["profile"], r["depths"], "-" if k != REFERENCE else "k-", lw=1.2 if k != REFERENCE else 2,
                        label=f"t_c/{k}")
        ax.invert_yaxis()
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("downslope velocity u·t")
        ax.set_ylabel("depth below the surface (d)")
        ax.set_title(f"AR {ar:g}", fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
        err_ax = axes[-1]
        pts = [(results[(ar, k)]["ms_per_step"] * k / TC, compare(results[(ar, k)], results[(ar, REFERENCE)])["profile"])
               for k in p["fractions"] if k != REFERENCE and "failed" not in results[(ar, k)]]
        if pts:
            err_ax.loglog(*zip(*pts), "o-", label=f"AR {ar:g}")
            err_ax.axhline(noises[ar]["profile"], ls=":", color=err_ax.lines[-1].get_color(),
                           label=f"AR {ar:g} sampling noise")
    axes[-1].set_xlabel("cost (ms per simulated time unit)")
    axes[-1].set_ylabel("profile error (relative to the surface speed)")
    axes[-1].grid(True, alpha=0.3, which="both")
    axes[-1].legend(fontsize=8)
    return finish(ctx, md, fig, "flow", "flowing layer against the time step", verdict(ctx, p, results, noises))


def verdict(ctx, p, results, noises):
    lines = ["\n**What this says about the default Δt = t_c/50.**"]
    agree = {}  # AR -> the time steps whose flow agrees with the reference within the realisations' spread
    for ar in p["ars"]:
        ref, nz = results[(ar, REFERENCE)], noises[ar]
        ran = [k for k in p["fractions"] if k != REFERENCE and "failed" not in results[(ar, k)]]
        errs = {k: compare(results[(ar, k)], ref) for k in ran}
        lines.append(f" AR {ar:g}: " + "; ".join(f"t_c/{k}: angle {fmt(errs[k]['angle'], 2)}°, profile "
                                                  f"{fmt(errs[k]['profile'], 2)}" for k in ran)
                     + f" (half-window noise: angle {fmt(nz['angle'], 2)}°, profile {fmt(nz['profile'], 2)}).")
        fine = [k for k in ran if k >= DEFAULT_K]
        if len(fine) >= 2:
            a = [abs(errs[k]["angle"]) for k in sorted(fine)]
            if a[-1] >= a[0]:  # a finer step is not closer to the reference
                lines.append(f" The errors do not fall from t_c/{min(fine)} to t_c/{max(fine)}: what is left is the "
                             "difference between two realisations of the chaotic flow, larger than the half-window "
                             "estimate (slow fluctuations outlast half a window), not the time step's error.")
        # A step agrees when its error is within the spread between realisations: the largest error
        # of the other steps at t_c/50 and finer (they differ from the reference by that realisation
        # noise alone), or three times the half-window noise, whichever is larger.
        def spread(k):
            return max([abs(errs[j]["angle"]) for j in fine if j != k] + [3 * nz["angle"]])
        agree[ar] = [k for k in ran if abs(errs[k]["angle"]) <= spread(k)]
        stopped = [k for k in p["fractions"] if "failed" in results[(ar, k)]]
        if stopped:
            lines.append(" Stopped by the stability guard: " + ", ".join(f"t_c/{k}" for k in stopped) + ".")
        coarse = [k for k in ran if k < 30]
        for k in coarse:
            if abs(errs[k]["angle"]) > 3 * max(nz["angle"], max(abs(errs[j]["angle"]) for j in fine) if fine else 0):
                lines.append(f" At t_c/{k} the flow is visibly different (angle {fmt(errs[k]['angle'], 2)}°).")
    stands = all(DEFAULT_K in agree[ar] for ar in p["ars"])
    coarsest = {ar: min(agree[ar]) if agree[ar] else None for ar in p["ars"]}
    finding = ("surface angle within the spread between realisations (the largest error of the other steps at t_c/50 "
               "and finer, or 3× the half-window noise) at " + "; ".join(f"AR {ar:g}: " + (", ".join(f"t_c/{k}" for k in sorted(agree[ar]))
                                                                      or "no step") for ar in p["ars"]))
    ctx.decide("time.dt", f"t_c/{DEFAULT_K}", DEFAULT_K, stands, finding)
    if stands:
        lines.append(f" **The flow supports the default t_c/{DEFAULT_K}**: there the flow agrees with the reference "
                     "within the variability between realisations (the largest error of the other steps at t_c/50 "
                     "and finer, or three times the half-window noise); the coarsest step that also does is "
                     + ", ".join(f"t_c/{coarsest[ar]} at AR {ar:g}" for ar in p["ars"]) + "."
                     + (" Every step measured agrees: the flow alone would allow a coarser default; the collisions' "
                        "accuracy (the time-step section) sets it." if all(coarsest[ar] == min(p["fractions"])
                                                                            for ar in p["ars"]) else
                        " Steps coarser than that are stopped by the guards or change the flow."))
    else:
        lines.append(f" **The flow at the default t_c/{DEFAULT_K} differs from the reference by more than the "
                     "variability between realisations**: a smaller default Δt is worth considering.")
    return "".join(lines) + "\n"
