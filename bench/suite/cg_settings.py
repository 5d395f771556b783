"""Section: cgtool's frame stride, grid and kernel width/type against run time and field error.

One drum trajectory (AR 2.5, cached) is coarse-grained with one setting varied at a time from a
base setting; each run is compared with the finest setting of its sweep (cgfields.errors). All
runs use blocks = 2 (measured to cost < 3 % here), whose two half-window fields give the
sampling noise of each run (cgfields.half_window_noise).
"""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import cgfields  # noqa: E402
from cgfields import FIELDS, LABEL  # noqa: E402
from suite import Section, fmt, md_table  # noqa: E402

TITLE = "cgtool: frame stride, grid and kernel against time and error"

# The drum: a fifth of the paper's area at the paper's fill (320 of 2000 bulk particles at R = 6
# instead of 15), AR 2.5, half a turn of run-in, then 1.5 turns (three half rotations, as the
# paper's S) at the default Δt_out = 0.01.
FULL = dict(
    sim=["--ar", "2.5", "--set", "drum.radius=6", "--set", "drum.n_spheres=160", "--set", "drum.n_spheroids=160",
         "--set", "drum.rotations=0.5", "--set", "drum.output_rotations=1.5"] + [
         "--set", "output.interval=0.01", "--set", "output.precision=double", "--set", "output.tracks_interval=0"],
    dt_out=[0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0],
    grids=[20, 24, 30, 40, 60, 80, 120],  # 24²: the paper drum's Δx/c = 0.5 on this 12 d square
    widths=[0.5, 0.75, 1.0, 1.5, 2.0],
    sweep_stride=10,      # grid and width sweeps: every 10th frame (Δt_out = 0.1)
    width_grid=80,        # width sweep grid: Δx = 0.15, c/Δx = 3.3 at the smallest width
)
QUICK = dict(
    sim=["--ar", "2.5", "--set", "drum.radius=6", "--set", "drum.n_spheres=80", "--set", "drum.n_spheroids=80",
         "--set", "drum.rotations=0.25", "--set", "drum.output_rotations=0.05", "--set", "output.interval=0.01",
         "--set", "output.precision=double", "--set", "output.tracks_interval=0"],
    dt_out=[0.01, 0.1], grids=[20, 40], widths=[0.5, 1.0], sweep_stride=1, width_grid=40,
)
BASE = {"grid": 60, "width": 1.0, "kernel": "lucy"}   # cgtool's and pipeline/cg.toml's defaults
PAPER_RADIUS = 15.0                                   # the paper drum's R: its grid spans [−R, R]²
DT_FRAME = 0.01                                       # output.interval of the simulation


def sets_of(stride, grid, width, kernel):
    return {"stride": stride, "grid.nx": grid, "grid.nz": grid, "kernel.width": width,
            "kernel.type": kernel, "blocks": 2}


def measure(ctx, traj, label, sets):
    out = ctx.scratch(label.replace(" ", "_").replace("=", ""))
    seconds, summary = cgfields.run_cg(ctx, traj, out, sets)
    q = cgfields.load(out)
    ctx.progress(f"{label}: {q['frames']} frames in {seconds:.1f} s")
    return {"label": label, "seconds": seconds, "frames": q["frames"], "q": q, "sets": sets}


def compare(runs, ref):
    for r in runs:
        r["err"] = cgfields.errors(r["q"], ref["q"])
        r["noise"] = cgfields.half_window_noise(r["q"])
        r["means"] = cgfields.flowing_means(r["q"])


def error_table(runs, first_col, extra_col=None):
    header = [first_col] + ([extra_col[0]] if extra_col else []) + ["frames", "time (s)"]
    header += [f"{LABEL[n]} rms" for n in FIELDS] + [f"⟨{LABEL[n]}⟩" for n in ("Phi_k", "Phi_g")] + ["S (abs)"]
    rows = []
    for r in runs:
        e = r["err"]
        row = [r["label"]] + ([extra_col[1](r)] if extra_col else []) + [r["frames"], fmt(r["seconds"], 3)]
        row += [fmt(e[f"rms_{n}"], 2) for n in FIELDS] + [fmt(e[f"mean_{n}"], 2) for n in ("Phi_k", "Phi_g")]
        row += [fmt(e["S"], 2)]
        rows.append(row)
    return md_table(header, rows)


def noise_table(runs, first_col):
    header = [first_col] + [f"{LABEL[n]} rms" for n in FIELDS] + [f"⟨{LABEL[n]}⟩" for n in ("Phi_k", "Phi_g")]
    header += ["S sem", "⟨Φ_k⟩ value", "⟨Φ_g⟩ value", "S (mean of halves)"]
    rows = []
    for r in runs:
        n = r["noise"]
        q = r["q"]
        row = [r["label"]] + [fmt(n[f"rms_{f}"], 2) for f in FIELDS] + [fmt(n[f"mean_{f}"], 2) for f in ("Phi_k", "Phi_g")]
        row += [fmt(n["S"], 2), fmt(r["means"]["Phi_k"], 3), fmt(r["means"]["Phi_g"], 3),
                f"{fmt(q['S_mean'], 3)} ({len(q['S'])} halves)"]
        rows.append(row)
    return md_table(header, rows)


COLOURS = {"phi": "tab:blue", "sigma": "tab:green", "Phi_k": "tab:red", "Phi_g": "tab:purple"}


def plot(ctx, name, groups, title):
    """Time against error, one panel for the field RMS errors and one for the means and S.
    groups: [(legend suffix, line style, runs)]."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for suffix, style, runs in groups:
        t = np.array([r["seconds"] for r in runs])
        for n in FIELDS:
            e = np.array([r["err"][f"rms_{n}"] for r in runs])
            keep = e > 0
            axes[0].plot(t[keep], e[keep], style, color=COLOURS[n], marker="o", ms=4, label=f"{LABEL[n]}{suffix}")
        for key, colour, lab in (("mean_Phi_k", "tab:red", "⟨Φ_k⟩"), ("mean_Phi_g", "tab:purple", "⟨Φ_g⟩"),
                                 ("S", "k", "S (absolute)")):
            e = np.array([r["err"][key] for r in runs])
            keep = e > 0
            axes[1].plot(t[keep], e[keep], style, color=colour, marker="s", ms=4, label=f"{lab}{suffix}")
        for r in runs:
            if r["err"]["rms_phi"] > 0:
                axes[0].annotate(r["label"], (r["seconds"], r["err"]["rms_phi"]), fontsize=7,
                                 xytext=(3, 3), textcoords="offset points")
    axes[0].set_ylabel("relative RMS error, flowing layer")
    axes[1].set_ylabel("mean error / layer RMS (S: absolute)")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time of tumbler-cg, 1 thread (s)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, y=1.02)
    path = ctx.figure(fig, name)
    plt.close(fig)
    return path


def stride_sweep(ctx, traj, p):
    runs = []
    for dt in p["dt_out"]:
        stride = max(1, round(dt / DT_FRAME))
        runs.append(measure(ctx, traj, f"{dt:g}", sets_of(stride, BASE["grid"], BASE["width"], BASE["kernel"])))
    compare(runs, runs[0])
    return runs


def grid_sweep(ctx, traj, p):
    runs = [measure(ctx, traj, f"{g}²", sets_of(p["sweep_stride"], g, BASE["width"], BASE["kernel"]))
            for g in p["grids"]]
    compare(runs, runs[-1])
    return runs


def width_sweep(ctx, traj, p):
    runs = {k: [measure(ctx, traj, f"{k} c={w:g}", sets_of(p["sweep_stride"], p["width_grid"], w, k))
                for w in p["widths"]] for k in ("lucy", "gaussian")}
    ref = runs["lucy"][0]
    compare(runs["lucy"] + runs["gaussian"], ref)
    return runs


def every(stride):
    return "Every frame" if stride == 1 else f"Every {stride}th frame"


def domain_edge(q):
    return float(q["x"][-1] - q["x"][0]) * len(q["x"]) / (len(q["x"]) - 1)


def run(ctx):
    p = QUICK if ctx.quick else FULL
    folder, info = ctx.cached_simulation("cg-drum-ar2.5", p["sim"])
    traj = f"{folder}/trajectory.h5"
    strides = stride_sweep(ctx, traj, p)
    grids = grid_sweep(ctx, traj, p)
    widths = width_sweep(ctx, traj, p)
    ref_q = strides[0]["q"]
    L = domain_edge(ref_q)
    figs = [plot(ctx, "stride", [("", "-", strides)], "frame stride (grid 60², Lucy c = 1)"),
            plot(ctx, "grid", [("", "-", grids)], f"grid ({every(p['sweep_stride']).lower()}, Lucy c = 1)"),
            plot(ctx, "width", [(" Lucy", "-", widths["lucy"]), (" Gaussian", "--", widths["gaussian"])],
                 f"kernel width and type (grid {p['width_grid']}², {every(p['sweep_stride']).lower()})")]
    md = describe_input(p, info, ref_q, L)
    md += stride_text(strides, figs[0])
    md += grid_text(grids, figs[1], p, L)
    md += width_text(widths, figs[2], p, L)
    md += defaults_text(ctx, strides, grids, widths, p, L, info["seconds"])
    return Section(md, figs)


def describe_input(p, info, q, L):
    n_flow = int(q["flowing"].sum())
    return (
        "**Input.** One trajectory, made once and cached (`tumbler-sim "
        f"{' '.join(p['sim'])}`, {info['seconds']:.0f} s on 1 thread when it was made, {info['created']}): "
        "a drum of radius 6 at the paper's fill, AR 2.5, frames every 0.01 time units with contacts. "
        "Every run is `tumbler-cg -j 1` with one option changed from the base setting (stride 1, "
        f"grid 60² over the drum's [−R, R]² = {L:g} d square, Lucy, c = 1: cgtool's defaults) and `blocks = 2`; "
        "the time is the wall time of the whole command (reading, CG, writing fields.h5 and vti) on a machine "
        "shared with other work, so it is good to ±20 %.\n\n"
        "**Errors.** Against the finest setting of each sweep (marked *ref*), in the spheres' constituent (the "
        "spheroids' φ, Φ_k, Φ_g are fixed by the spheres': Σ_ν φ^ν = 1, Σ_ν Φ^ν = 0 at every point):\n"
        "- *rms*: the relative RMS difference over the reference's flowing layer, "
        "√(Σ|a − a_ref|² / Σ|a_ref|²) (Frobenius norm for σ = σ^c + σ^k, the bulk contact + kinetic stress); "
        "where the grids differ, the finer reference is interpolated bilinearly onto the coarser run's points "
        "(`bench/suite/metrics.py`), so the error is that of the values the run writes at its own points, where "
        "the fit evaluates its residuals;\n"
        "- ⟨Φ_k⟩, ⟨Φ_g⟩: error of the flowing-layer mean (each run's own layer, as in cg-summary.json), divided by "
        "the reference's RMS over its layer (⟨Φ_k⟩ is often near 0, so a plain relative error would blow up);\n"
        "- S: absolute difference of the mean of S over the half rotations.\n\n"
        "**Discretisation error or sampling noise.** The grid and width sweeps use the same frames in every run, "
        "so their differences are discretisation (grid) and smoothing (width, kernel) effects, not sampling noise. "
        "The stride sweep changes the frames averaged, so its error is sampling noise. The noise of each run is "
        "estimated from its own two half windows (blocks = 2: the halves a, b give σ_mean ≈ |a − b|/2, in the "
        "same norms) and, for S, by the standard error of the mean over the half rotations. This is the "
        "uncertainty of the window's mean about the long-time mean, slow changes of the bed between the halves "
        "included, so it is an upper estimate of the noise; a setting whose error is below it changes the "
        "result by less than the trajectory's length can resolve. The reference's flowing layer has "
        f"{n_flow} of {q['flowing'].size} grid points.\n\n")


def stride_text(runs, fig):
    ref = runs[0]
    noise = ref["noise"]
    md = "### Frame stride (Δt_out)\n\n"
    md += (f"Base setting, every stride-th frame (Δt_out = stride × 0.01); reference *ref* = Δt_out 0.01 "
           f"({ref['frames']} frames).\n\n")
    runs[0]["label"] += " (ref)"
    md += error_table(runs, "Δt_out") + "\n\n"
    md += "Sampling noise of each run (half-window estimate; ⟨Φ⟩ and S values for scale):\n\n"
    md += noise_table(runs, "Δt_out") + "\n\n"
    md += f"![time against error, frame stride]({fig})\n\n"
    return md


def grid_text(runs, fig, p, L):
    md = "### Grid resolution\n\n"
    md += (f"{every(p['sweep_stride'])} (Δt_out = {p['sweep_stride'] * DT_FRAME:g}), Lucy c = 1, "
           f"n × n points over the {L:g} d square; reference *ref* = {runs[-1]['label']}. Δx/c is what transfers "
           "to another drum: the paper's drum (R = 15) on the default 60² has Δx = 0.5 d = c/2.\n\n")
    exact = [r["label"] for r in runs[:-1] if r["err"]["rms_phi"] < 1e-12]
    md += ("φ, σ and Φ_g are kernel sums evaluated at each grid point (docs/theory.md §2–3), so their value at a "
           "point does not depend on the grid: their columns show only the error of interpolating the reference "
           "onto the run's points"
           + (f" (round-off at {', '.join(exact)}, whose points are points of the reference grid)" if exact else "")
           + ". The grid enters through Φ_k (∇_n σ_n^k by finite differences on the grid, docs/theory.md §3), the "
           "flowing layer (found column by column, §5) and the means and S (sums over the grid points).\n\n")
    runs[-1]["label"] += " (ref)"
    md += error_table(runs, "grid", ("Δx/c", lambda r: fmt(L / r["sets"]["grid.nx"] / r["sets"]["kernel.width"], 2)))
    md += "\n\nSampling noise of each run (for comparison; the grid error above is not noise):\n\n"
    md += noise_table(runs, "grid") + "\n\n"
    md += f"![time against error, grid]({fig})\n\n"
    return md


def width_text(widths, fig, p, L):
    runs = widths["lucy"] + widths["gaussian"]
    md = "### Kernel width and type\n\n"
    dx = L / p["width_grid"]
    md += (f"Grid {p['width_grid']}² (Δx = {dx:.3g} d), {every(p['sweep_stride']).lower()}; c = `kernel.width`, the "
           "cut-off (Lucy: ψ ∝ (1 + 3r/c)(1 − r/c)³; Gaussian: s = c/3, truncated at c; docs/theory.md §1). "
           f"Reference *ref* = {runs[0]['label']} for both kernels, so the column is the change from the "
           "narrowest Lucy kernel: the smoothing a wider kernel adds, plus the noise it removes (compare the noise "
           "table), not an error of the wider kernel alone.\n\n")
    widths["lucy"][0]["label"] += " (ref)"
    md += error_table(runs, "kernel") + "\n\n"
    md += "Sampling noise of each run:\n\n" + noise_table(runs, "kernel") + "\n\n"
    md += f"![time against error, kernel width and type]({fig})\n\n"
    return md


def growth(r, ref):
    """How much the run's error, added in quadrature to the reference's half-window noise, raises
    the uncertainty of its worst field: max_n √(noise² + err²)/noise − 1."""
    return max(np.hypot(ref["noise"][f"rms_{n}"], r["err"][f"rms_{n}"]) / ref["noise"][f"rms_{n}"] - 1
               for n in FIELDS)


def pct(x):
    return f"{100 * x:.2g} %"


def find(runs, key, value):
    return next((r for r in runs if r["sets"][key] == value), None)


def stride_defaults(ctx, strides, sim_seconds):
    ref = strides[0]
    by_dt = {r["label"].split()[0]: r for r in strides}  # labels start with the Δt_out value
    within = [r for r in strides[1:] if growth(r, ref) <= 0.10]
    last_ok = None
    for r in strides[1:]:  # the run of strides, from the smallest, that stay within 10 %
        if r not in within:
            break
        last_ok = r
    last = strides[-1]["err"]
    order = sorted(FIELDS, key=lambda n: -last[f"rms_{n}"])
    md = ("- **Stride (Δt_out).** Its error is sampling noise, from the frames left out. At the largest stride "
          "it is, from the largest: " + ", ".join(f"{LABEL[n]} {fmt(last[f'rms_{n}'], 2)}" for n in order) + ". ")
    if last["rms_Phi_g"] > 10 * last["rms_phi"]:
        md += ("Φ_g = (φ − f^c) g_n changes far more than φ, so the frame-to-frame noise is in the contact-stress "
               "fraction f^c. ")
    md += "Added in quadrature to the window's own half-window noise, it raises the uncertainty of the worst field by "
    md += ", ".join(f"{pct(growth(r, ref))} at Δt_out = {r['label'].split()[0]}" for r in strides[1:]) + "; "
    if last_ok:
        md += f"up to Δt_out = {last_ok['label'].split()[0]} the rise stays within 10 %. "
    else:
        md += "already the smallest stride above 1 raises it by more than 10 %. "
    r01 = by_dt.get("0.1")
    if r01:
        per1, per01 = ref["seconds"] / ref["frames"], r01["seconds"] / r01["frames"]
        md += (f"The time fell from {fmt(ref['seconds'], 3)} s to {fmt(r01['seconds'], 3)} s at Δt_out = 0.1, "
               + ("not in proportion to the frames" if per01 > 1.3 * per1 else "about in proportion to the frames")
               + f" ({fmt(1e3 * per1, 2)} ms per frame at stride 1, {fmt(1e3 * per01, 2)} at Δt_out = 0.1). ")
    worst_rise = max(growth(r, ref) for r in strides[1:])
    ctx.decide("stride", "1 (every frame written)", 1,
               ref["seconds"] < sim_seconds and worst_rise > 0,
               f"CG of every frame {fmt(ref['seconds'], 3)} s against {fmt(sim_seconds, 3)} s to simulate them; "
               f"fewer frames raise the worst field's uncertainty, by up to {pct(worst_rise)}")
    md += (f"**Default: every written frame (stride 1), unchanged.** (This section's trajectory has frames every "
           f"{DT_FRAME:g}; tumbler-sim writes every 0.03 by default, which the storage section measures against "
           "0.01 on the paper drum.) The CG of all frames took "
           f"{fmt(ref['seconds'], 3)} s against {fmt(sim_seconds, 3)} s to simulate them, and every frame lowers the "
           "noise of Φ_g and Φ_k")
    if r01:
        md += (f"; Δt_out = 0.1 ({fmt(ref['seconds'] / r01['seconds'], 2)}× faster, uncertainty "
               f"+{pct(growth(r01, ref))}) is a cheap setting for exploring the other options")
    return md + ".\n"


def grid_defaults(ctx, grids, L):
    """The rule: the grid that has the paper drum's Δx/c (60² over [−15, 15]², c = 1: 0.5) must keep
    every field's error below half its half-window noise."""
    ref = grids[-1]
    name = lambda r: r["label"].split()[0]  # noqa: E731
    passes = lambda r: all(r["err"][f"rms_{n}"] <= 0.5 * r["noise"][f"rms_{n}"] for n in FIELDS)  # noqa: E731
    paper_dx = 2 * PAPER_RADIUS / BASE["grid"]
    md = ("- **Grid.** The values of φ, σ and Φ_g at a point do not depend on the grid; Φ_k (a finite difference "
          "of σ_n^k), the flowing layer, the means and S do. The grid spans [−R, R]², so what transfers between "
          f"drums is Δx/c: the paper drum's default, {BASE['grid']}² over [−{PAPER_RADIUS:g}, {PAPER_RADIUS:g}]², has "
          f"Δx/c = {fmt(paper_dx, 2)}. ")
    eq = [r for r in grids[:-1] if abs(L / r["sets"]["grid.nx"] - paper_dx) < 1e-6 * paper_dx]
    good = [r for r in grids[:-1] if passes(r)]
    coarsest = max(good, key=lambda r: L / r["sets"]["grid.nx"]) if good else None
    if coarsest:
        md += (f"The coarsest grid here whose error stays below half the noise in every field is {name(coarsest)} "
               f"(Δx/c = {fmt(L / coarsest['sets']['grid.nx'], 2)}). ")
    if eq:
        r = eq[0]
        e, nz = r["err"], r["noise"]
        ok = passes(r)
        errs = ", ".join(f"{LABEL[n]} {fmt(e[f'rms_{n}'], 2)} ({fmt(nz[f'rms_{n}'], 2)})" for n in FIELDS)
        md += (f"At the paper drum's Δx/c, {name(r)} here, the errors against {name(ref)} are {errs} (half-window "
               f"noise in brackets), ⟨Φ_k⟩ {fmt(e['mean_Phi_k'], 2)}, ⟨Φ_g⟩ {fmt(e['mean_Phi_g'], 2)}, S "
               f"{fmt(e['S'], 2)}. ")
        ctx.decide("grid.nx, grid.nz", f"{BASE['grid']}² over [−R, R]² (Δx/c = {fmt(paper_dx, 2)} at R = "
                   f"{PAPER_RADIUS:g})", BASE["grid"], ok,
                   f"at Δx/c = {fmt(paper_dx, 2)} ({name(r)} on this R = {fmt(L / 2, 2)} drum) Φ_k is off by "
                   f"{fmt(e['rms_Phi_k'], 2)} against a noise of {fmt(nz['rms_Phi_k'], 2)}, "
                   + ("every field below half its noise" if ok else "so not every field is below half its noise")
                   + "; the coarsest grid that passes has Δx/c = "
                   + (fmt(L / coarsest["sets"]["grid.nx"], 2) if coarsest else "–")
                   + ("" if ok else f". Kept at {BASE['grid']}²: the reference's grid and issue 4's default; on the "
                      "paper-scale AR 2.5 run the same rule passes at 60² (docs/results.md), and a study of Φ_k "
                      "should use 80²"))
        if ok:
            md += (f"Every field's error is below half its noise there: **default {BASE['grid']}² (the paper's, "
                   "design.md §5) stands** for the paper drum. Φ_k carries the grid's error, which finer grids "
                   "keep lowering; docs/results.md repeats this check on the paper-scale AR 2.5 run and says when "
                   "to use a finer grid.\n")
        else:
            md += (f"Some field's error is not below half its noise there: **by this rule the paper drum's grid "
                   f"should be finer than {BASE['grid']}²** (Δx/c ≤ "
                   + (fmt(L / coarsest["sets"]["grid.nx"], 2) if coarsest else "that of the reference") + "). "
                   f"This drum's flowing layer is thinner in particle diameters than the paper drum's (R = "
                   f"{fmt(L / 2, 2)} against {PAPER_RADIUS:g}): steeper gradients, so a larger finite-difference "
                   "error in Φ_k at one Δx/c, is the likely reason the rule is harder to meet here. "
                   f"The default stays {BASE['grid']}²: the reference used it (design.md §5) and issue 4 specifies "
                   "it. docs/results.md applies the same rule to the paper-scale AR 2.5 run, where it passes at "
                   f"{BASE['grid']}², and says when a study of Φ_k should use 80².\n")
    else:
        ok = bool(coarsest) and L / coarsest["sets"]["grid.nx"] >= paper_dx
        ctx.decide("grid.nx, grid.nz", f"{BASE['grid']}² over [−R, R]²", BASE["grid"], ok,
                   f"no grid of this sweep has the paper drum's Δx/c = {fmt(paper_dx, 2)}; the coarsest that "
                   "passes has Δx/c = " + (fmt(L / coarsest["sets"]["grid.nx"], 2) if coarsest else "–"))
        md += (f"No grid of this sweep has Δx/c = {fmt(paper_dx, 2)}: **default {BASE['grid']}² "
               + ("stands** by the coarsest grid that passes.\n" if ok else "is not confirmed by this sweep**.\n"))
    return md


def kernel_defaults(ctx, widths):
    lucy, gauss = widths["lucy"], widths["gaussian"]
    l05, g05 = lucy[0], gauss[0]
    l1, g1 = find(lucy, "kernel.width", 1.0), find(gauss, "kernel.width", 1.0)
    md = "- **Kernel.** "
    below = None
    if g05["sets"]["kernel.width"] == l05["sets"]["kernel.width"]:
        e = g05["err"]
        below = all(e[f"rms_{n}"] < l05["noise"][f"rms_{n}"] for n in FIELDS)
        md += (f"At the same cut-off the Gaussian (s = c/3) and Lucy kernels differ by less than the noise in every "
               f"field" if below else "At the same cut-off the Gaussian (s = c/3) and Lucy kernels differ by more "
               "than the noise in some field")
        md += (f" (c = {l05['sets']['kernel.width']:g}: φ {fmt(e['rms_phi'], 2)}, Φ_k {fmt(e['rms_Phi_k'], 2)}, "
               f"Φ_g {fmt(e['rms_Phi_g'], 2)} apart; noise of Φ_k {fmt(l05['noise']['rms_Phi_k'], 2)}, "
               f"Φ_g {fmt(l05['noise']['rms_Phi_g'], 2)})")
    if l1 and g1:
        md += (f", and the Gaussian took {fmt(g1['seconds'] / l1['seconds'], 2)}× the time at c = 1 (its contact "
               "line integral is not vectorised, docs/performance.md). **Default Lucy: unchanged.** ")
    widths_text = ", ".join(f"{r['sets']['kernel.width']:g}" for r in lucy)
    lowers = lucy[-1]["noise"]["rms_Phi_k"] < lucy[0]["noise"]["rms_Phi_k"]
    md += ("The width is a choice of resolution rather than a setting that converges: a wider kernel "
           + ("lowers" if lowers else "does not lower") + " the noise (Φ_k: " + ", ".join(f"{fmt(r['noise']['rms_Phi_k'], 2)} at c = {r['sets']['kernel.width']:g}"
                                      for r in lucy)
           + ") and smooths the fields, which changes the results themselves: S = "
           + ", ".join(f"{fmt(r['q']['S_mean'], 2)}" for r in lucy)
           + f" for c = {widths_text} "
           f"(sem over the half rotations {fmt(l05['noise']['S'], 2)}), ⟨Φ_g⟩ = "
           + ", ".join(f"{fmt(r['means']['Phi_g'], 2)}" for r in lucy) + ". ")
    if np.sign(lucy[0]["means"]["Phi_g"]) != np.sign(lucy[-1]["means"]["Phi_g"]):
        md += "⟨Φ_g⟩ even changes sign over this range. "
    slower = l1["seconds"] < g1["seconds"] if l1 and g1 else None
    ctx.decide("kernel.type", "lucy", BASE["kernel"], bool(below) and bool(slower),
               "Gaussian and Lucy " + ("differ by less than the noise" if below else "differ by more than the noise"
                                       if below is not None else "not compared at one cut-off")
               + (f"; the Gaussian takes {fmt(g1['seconds'] / l1['seconds'], 2)}× the time" if l1 and g1 else ""))
    ctx.decide("kernel.width", "1 (the paper's c, in sphere diameters)", BASE["width"], True,
               "a choice of resolution, not a setting that converges: S = "
               + ", ".join(f"{fmt(r['q']['S_mean'], 2)}" for r in lucy) + f" for c = {widths_text}; "
               "kept at the paper's so that results compare with it")
    md += ("**Default c = 1 (MercuryCG's setWidth(1), the paper's): unchanged**; results at different widths "
           "are not comparable, S least of all.\n")
    return md


def defaults_text(ctx, strides, grids, widths, p, L, sim_seconds):
    """The defaults and why, with the numbers of this run (the wording follows the numbers)."""
    md = "### Defaults\n\n"
    md += ("cgtool's defaults and pipeline/cg.toml agree: stride 1 (every written frame), grid "
           "60 × 60 over [−R, R]², Lucy, c = 1 (pipeline/cg.toml adds blocks = 10 for the fit's bootstrap). "
           "What this run says about each:\n\n")
    md += stride_defaults(ctx, strides, sim_seconds)
    md += grid_defaults(ctx, grids, L)
    md += kernel_defaults(ctx, widths)
    return md + "\n"
