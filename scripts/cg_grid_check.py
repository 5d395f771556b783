#!/usr/bin/python3
"""The CG grid's error on a stored trajectory of any size: a paper-size check of cg_settings's rule.

    /usr/bin/python3 scripts/cg_grid_check.py TRAJECTORY --build BUILD --out DIR
        [--grids 40 60 80 120 160] [--stride 4] [--threads 1]

Coarse-grains TRAJECTORY (docs/trajectory-format.md) with tumbler-cg at each n × n grid over the
drum (Lucy, c = 1, blocks = 2, every `stride`-th frame), compares each with the finest grid in the
norms of the benchmark suite (bench/suite/cgfields.py: relative RMS over the flowing layer of the
spheres' φ, the bulk σ, Φ_k, Φ_g; errors of the layer means; S) and prints a markdown table with
the half-window noise of each run beside it, and the time of each run. The CG outputs stay in
DIR/grid-<n>/. make bench measures the same on a small drum (docs/benchmarks.md, the cgtool
section); this script applies it to a trajectory too large for make bench (the paper run).
"""
import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "bench", "suite"))
import cgfields  # noqa: E402
from cgfields import FIELDS, LABEL  # noqa: E402
from suite import BenchError, Context, fmt, md_table  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("trajectory")
    p.add_argument("--build", required=True, help="CMake build folder with cgtool/tumbler-cg")
    p.add_argument("--out", required=True, help="folder for the CG outputs")
    p.add_argument("--grids", type=int, nargs="+", default=[40, 60, 80, 120, 160])
    p.add_argument("--stride", type=int, default=4)
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args()
    if not os.path.exists(a.trajectory):
        sys.exit(f"cg_grid_check.py: {a.trajectory}: no such file")
    if a.stride < 1 or a.threads < 1 or min(a.grids) < 4:
        sys.exit("cg_grid_check.py: --stride and --threads must be >= 1, every grid >= 4")
    ctx = Context(a.build, a.out, quick=False, threads=a.threads)
    ctx.section = "cg_grid_check"
    grids = sorted(set(a.grids))
    runs = {}
    for n in grids:
        out = os.path.join(os.path.abspath(a.out), f"grid-{n}")
        os.makedirs(out, exist_ok=True)
        sets = {"stride": a.stride, "grid.nx": n, "grid.nz": n, "kernel.type": "lucy", "kernel.width": 1.0,
                "blocks": 2}
        try:
            seconds, _ = cgfields.run_cg(ctx, os.path.abspath(a.trajectory), out, sets)
        except BenchError as e:
            sys.exit(f"cg_grid_check.py: {e}")
        q = cgfields.load(out)
        runs[n] = {"seconds": seconds, "q": q}
        ctx.progress(f"{n}²: {q['frames']} frames in {seconds:.1f} s")
    ref = runs[grids[-1]]["q"]
    half = (ref["x"][-1] - ref["x"][0]) / 2 + (ref["x"][1] - ref["x"][0]) / 2  # the grid's half width
    rows = []
    for n in grids:
        q = runs[n]["q"]
        err = cgfields.errors(q, ref)
        noise = cgfields.half_window_noise(q)
        rows.append([f"{n}²", fmt(2 * half / n, 3), fmt(runs[n]["seconds"], 3)]
                    + [f"{fmt(err[f'rms_{f}'], 2)} ({fmt(noise[f'rms_{f}'], 2)})" for f in FIELDS]
                    + [fmt(err["mean_Phi_k"], 2), fmt(err["mean_Phi_g"], 2), f"{fmt(q['S_mean'], 4)}"])
    print(f"{a.trajectory}: {ref['frames']} frames (stride {a.stride}), Lucy c = 1, against {grids[-1]}²; "
          "field errors: relative RMS over the flowing layer (in brackets the run's half-window noise)\n")
    print(md_table(["grid", "Δx / c", "CG (s)"] + [LABEL[f] for f in FIELDS] + ["⟨Φ_k⟩", "⟨Φ_g⟩", "S"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
