"""Section: single against double precision of the trajectory file (output.precision).

The same small drum is simulated twice from the same seed, once writing doubles and once floats.
The file's precision is only how frames are stored, so the two runs must be the same simulation:
every stored float must be its double counterpart rounded to nearest (at most half a float
spacing apart, metrics.float_rounding_ulps), and the contact tables must hold the same pairs.
Then both files are coarse-grained with the default options and the fields compared.
"""
import os

import h5py
import numpy as np

import cgfields
import metrics
from suite import BenchError, Section, fmt, md_table

TITLE = "Trajectory precision: single against double"

SIM = ["--ar", "2.5", "--set", "drum.radius=6", "--set", "drum.n_spheres=80", "--set", "drum.n_spheroids=80",
       "--set", "drum.rotations=0.25"]
FULL_OUTPUT = ["--set", "drum.output_rotations=0.25"]
QUICK_OUTPUT = ["--set", "drum.output_rotations=0.03"]
REALS = ["particles/bulk/position/value", "particles/bulk/velocity/value", "particles/bulk/angular_velocity/value",
         "particles/bulk/orientation/value", "contacts/point", "contacts/force"]
INTS = ["contacts/offset", "contacts/i", "contacts/j"]
# Compared fields: (label, group, dataset); stresses are the bulk contact and kinetic parts.
FIELDS = [("ρ (bulk)", "bulk", "density"), ("u (bulk)", "bulk", "velocity"),
          ("σ^c (bulk)", "bulk", "contact_stress"), ("σ^k (bulk)", "bulk", "kinetic_stress"),
          ("φ (spheres)", "spheres", "volume_fraction"), ("u_n^ν − u_n (spheres)", "spheres", "percolation_velocity"),
          ("Φ_k (spheres)", "spheres", "Phi_k"), ("Φ_g (spheres)", "spheres", "Phi_g")]
CHUNK = 256  # frames compared at a time


def same_simulation(single, double):
    """Check that the float file is the double file rounded; returns rows for the table."""
    rows = []
    with h5py.File(single, "r", locking=False) as s, h5py.File(double, "r", locking=False) as d:
        for path in INTS:
            if path in d and not np.array_equal(s[path][()], d[path][()]):
                raise BenchError(f"{single} and {double}: '{path}' differ: the two runs are not the same simulation")
        for path in REALS:
            if path not in d:
                continue
            ds, dd = s[path], d[path]
            if ds.shape != dd.shape:
                raise BenchError(f"'{path}': shape {ds.shape} in {single} against {dd.shape} in {double}")
            if ds.dtype != np.float32 or dd.dtype != np.float64:
                raise BenchError(f"'{path}': stored as {ds.dtype} and {dd.dtype}, expected float32 and float64")
            worst = max((metrics.float_rounding_ulps(ds[i:i + CHUNK], dd[i:i + CHUNK])
                         for i in range(0, ds.shape[0], CHUNK)), default=0.0)
            if worst > 0.5:
                raise BenchError(f"'{path}': a float differs from its double by {worst:.3g} float spacings "
                                 "(> 0.5): the two runs are not the same simulation")
            rows.append([f"`/{path}`", " × ".join(str(n) for n in ds.shape), fmt(worst, 3)])
    return rows


# Grid points inside the material: the bulk's solid fraction at least this. Beyond the grains the
# density is a kernel's tail (down to 1e-17 of its peak), and Φ_k = (f^c − f^k) ∇_n σ_n^k / ρ, a
# ratio of two such tails, reached 7e11 at such a point in a quick run: a float's rounding there
# moved it by 2 % of its (meaningless) value, which then dominated the whole comparison.
INSIDE = 1e-3


def field_rows(qs, qd):
    rows = []
    inside = np.nan_to_num(qd["fields/bulk/solid_fraction"]) >= INSIDE
    for label, group, name in FIELDS:
        a, b = qs[f"fields/{group}/{name}"], qd[f"fields/{group}/{name}"]
        rows.append([label, fmt(metrics.rel_max(a, b, inside), 2), fmt(metrics.rel_rms(a, b, inside), 2)])
    return rows


def load_fields(outdir):
    out = {}
    with h5py.File(os.path.join(outdir, "fields.h5"), "r", locking=False) as f:
        for _, group, name in FIELDS:
            out[f"fields/{group}/{name}"] = f[f"fields/{group}/{name}"][()]
        out["fields/bulk/solid_fraction"] = f["fields/bulk/solid_fraction"][()]
        out["flowing"] = f["fields/bulk/flowing"][()].astype(bool)
    return out


def run(ctx):
    output = QUICK_OUTPUT if ctx.quick else FULL_OUTPUT
    runs = {}
    for prec in ("double", "single"):
        folder, info = ctx.cached_simulation(f"precision-{prec}", SIM + output + ["--set", f"output.precision={prec}"])
        runs[prec] = {"traj": os.path.join(folder, "trajectory.h5"), "info": info}
        runs[prec]["bytes"] = os.path.getsize(runs[prec]["traj"])
    ctx.progress("comparing the stored frames of the two runs")
    check_rows = same_simulation(runs["single"]["traj"], runs["double"]["traj"])
    for prec in ("double", "single"):
        out = ctx.scratch(prec)
        seconds, summary = cgfields.run_cg(ctx, runs[prec]["traj"], out, {"blocks": 2})
        runs[prec].update(cg_seconds=seconds, summary=summary, q=cgfields.load(out), raw=load_fields(out))
        ctx.progress(f"coarse-grained the {prec} file in {seconds:.1f} s")
    return Section(describe(ctx, runs, check_rows, output))


def describe(ctx, runs, check_rows, output):
    d, s = runs["double"], runs["single"]
    frames = d["q"]["frames"]
    md = (f"**Input.** `tumbler-sim {' '.join(SIM + output)}` twice, with `--set output.precision=double` and "
          f"`=single` (same seed, 1 thread, cached), {frames} frames with contacts. Both files are coarse-grained "
          "with cgtool's defaults (60², Lucy c = 1, every frame).\n\n")
    md += md_table(["file", "size (MB)", "bytes per frame", "simulation (s)", "tumbler-cg (s)"],
                   [[p, fmt(r["bytes"] / 1e6, 4), fmt(r["bytes"] / frames, 4), fmt(r["info"]["seconds"], 3),
                     fmt(r["cg_seconds"], 3)] for p, r in (("double", d), ("single", s))])
    md += (f"\n\nThe single file is {fmt(s['bytes'] / d['bytes'], 3)} of the double one (the ids and offsets of "
           "the contact table and the per-frame times stay integers and doubles).\n\n")
    md += ("**Same simulation.** Every value stored as float is its double counterpart rounded to nearest (at most "
           "half a float spacing apart), and the contact tables hold the same pairs in every frame, so only the "
           "file's precision differs, not the simulation (checked here, frame by frame; a difference would stop "
           "the run):\n\n")
    md += md_table(["dataset", "shape", "largest difference / float spacing"], check_rows) + "\n\n"
    md += ("**Error in the fields** from reading floats instead of doubles, over every grid point inside the "
           f"material (the bulk's solid fraction at least {INSIDE:g}) where the field is defined: *max* = "
           "max|a − a_double| / max|a_double|, *rms* = √(Σ|a − a_double|² / Σ|a_double|²) (Frobenius norm for "
           "vectors and tensors). Beyond the grains the fields are ratios of kernel tails (Φ_k reached 7e11 there) "
           "and are left out.\n\n")
    md += md_table(["field", "max", "rms"], field_rows(s["raw"], d["raw"])) + "\n\n"
    md += scalars(d, s)
    md += against_noise(ctx, d, s)
    return md


def against_noise(ctx, d, s):
    """The precision error next to the sampling noise of the same run (cgtool section's norms)."""
    err = cgfields.errors(s["q"], d["q"])
    noise = cgfields.half_window_noise(d["q"])
    rows = [[cgfields.LABEL[n], fmt(err[f"rms_{n}"], 2), fmt(noise[f"rms_{n}"], 2),
             fmt(err[f"rms_{n}"] / noise[f"rms_{n}"], 2)] for n in cgfields.FIELDS]
    worst = max(err[f"rms_{n}"] / noise[f"rms_{n}"] for n in cgfields.FIELDS)
    md = ("\nIn the norms of the cgtool section (relative RMS over the flowing layer, spheres; noise from the "
          "double run's two half windows):\n\n")
    md += md_table(["field", "single − double", "sampling noise", "ratio"], rows) + "\n\n"
    md += (f"**What it means.** Storing floats changes the fields by at most {fmt(worst, 2)} of their sampling "
           f"noise here, and the file shrinks to {fmt(s['bytes'] / d['bytes'], 3)} of its size (a paper run: "
           f"13.8 GB with doubles, docs/performance.md, would take about {fmt(13.8 * s['bytes'] / d['bytes'], 2)} GB). ")
    ctx.decide("output.precision", '"double"', "double", True,
               f"single precision: {fmt(s['bytes'] / d['bytes'], 3)} of the size, fields changed by at most "
               f"{fmt(worst, 2)} of their sampling noise; kept double because the file is also the record of the run "
               "(positions and contact forces for other analyses) and reading is a small part of the CG's time")
    if worst < 1e-2:
        md += ("For a trajectory that is only coarse-grained the data allow `output.precision = \"single\"`. The "
               "default stays `\"double\"`: the file is also the record of the run (positions to compare "
               "runs bit for bit, contact forces for other analyses), and reading is a small part of the "
               "CG's time (docs/performance.md), so single precision saves disk, not time.\n")
    else:
        md += "That is not negligible against the noise: keep `output.precision = \"double\"` (the default).\n"
    return md


def scalars(d, s):
    rows = []
    for key in ("Phi_k_mean", "Phi_g_mean"):
        a, b = s["summary"][key]["spheres"], d["summary"][key]["spheres"]
        rows.append([f"⟨{cgfields.LABEL[key[:5]]}⟩ (spheres, flowing layer)", fmt(b, 6), fmt(a, 6),
                     fmt(abs(a - b), 2) if a is not None and b is not None else "–",
                     fmt(abs(a - b) / abs(b), 2) if a is not None and b not in (None, 0) else "–"])
    sa, sb = s["q"]["S_mean"], d["q"]["S_mean"]
    rows.append(["S (mean of halves)", fmt(sb, 6), fmt(sa, 6), fmt(abs(sa - sb), 2),
                 fmt(abs(sa - sb) / abs(sb), 2) if sb else "–"])
    flow_diff = int((s["raw"]["flowing"] != d["raw"]["flowing"]).sum())
    md = md_table(["quantity", "double", "single", "difference", "relative"], rows)
    md += (f"\n\nThe flowing layer differs at {flow_diff} of {d['raw']['flowing'].size} grid points "
           f"({int(d['raw']['flowing'].sum())} flowing with doubles).\n")
    return md
