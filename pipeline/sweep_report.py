#!/usr/bin/python3
"""The cross-AR summary of a sweep: S(AR) with error bars (paper Fig. 4), <Phi_g>, <Phi_k> and their
sum against AR (Fig. 7), c(AR) with both error bars, summary.md and summary.json.

Usage: sweep_report.py -o OUTDIR AR=RUNDIR [AR=RUNDIR ...] [--cg NAME] [--fit NAME]
  RUNDIR is a results/AR<value>[-smoke] folder; its CG and fit outputs are RUNDIR/<cg>/cg-summary.json
  and RUNDIR/<fit>/fit.json (defaults cg, fit). Phi means are those of the spheres.
"""
import argparse
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load(ar, run, cg, fit):
    paths = {"cg": os.path.join(run, cg, "cg-summary.json"), "fit": os.path.join(run, fit, "fit.json")}
    out = {"AR": ar, "run": run}
    for k, p in paths.items():
        if not os.path.exists(p):
            print(f"sweep_report.py: missing {p} (run make pipeline AR={ar} first)", file=sys.stderr)
            sys.exit(2)
        with open(p) as f:
            out[k] = json.load(f)
    return out


def row(r, constituent="spheres"):
    cg, fit = r["cg"], r["fit"]
    pk = cg.get("Phi_k_mean", {}).get(constituent)
    pg = cg.get("Phi_g_mean", {}).get(constituent)
    return {"AR": r["AR"], "S": cg["S"]["mean"], "S_sem": cg["S"]["sem"], "Phi_k": pk, "Phi_g": pg,
            "Phi_sum": None if pk is None or pg is None else pk + pg, "c": fit["c"],
            "sigma_c_covariance": fit["sigma_c_covariance"], "sigma_c_bootstrap": fit.get("sigma_c_bootstrap"),
            "R2": fit["R2"], "run": r["run"]}


def nan(v):
    return np.nan if v is None else v


def err(values):
    """Error bars, or None when none is known (matplotlib 3.6 fails on all-NaN error bars)."""
    a = np.array([nan(v) for v in values], dtype=float)
    return a if np.isfinite(a).any() else None


def ar_axis(ax, ar):
    """AR on a log axis when the sweep spans oblate and prolate shapes (AR = 0.1 and 10 are
    equally far from a sphere), with the sphere marked."""
    if ar.min() > 0 and ar.max() / ar.min() > 3:
        ax.set_xscale("log")
        ax.set_xticks(ar)
        ax.set_xticklabels([f"{a:g}" for a in ar])
    ax.axvline(1, color="0.8", lw=0.7, ls=":")
    ax.set_xlabel("AR")


def figures(rows, out):
    ar = np.array([r["AR"] for r in rows])
    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.errorbar(ar, [r["S"] for r in rows], yerr=err(r["S_sem"] for r in rows), fmt="o-", capsize=3)
    ax.axhline(0, color="0.5", lw=0.7)
    ar_axis(ax, ar)
    ax.set_ylabel("S (mean ± sem)")
    ax.set_title("Segregation index against aspect ratio (Fig. 4)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "S_vs_AR.png"), dpi=150)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(5, 7), sharex=True)
    for ax, key, lab in zip(axes, ("Phi_g", "Phi_k", "Phi_sum"),
                            (r"$\langle\Phi_g\rangle$", r"$\langle\Phi_k\rangle$",
                             r"$\langle\Phi_g\rangle + \langle\Phi_k\rangle$")):
        v = np.array([nan(r[key]) for r in rows])
        s = np.array([r["S"] for r in rows])
        ax.plot(ar, v, "k-", lw=0.7)
        ax.scatter(ar[s >= 0], v[s >= 0], marker="^", color="tab:blue", label="S ≥ 0 (spheres outwards)")
        ax.scatter(ar[s < 0], v[s < 0], marker="o", color="tab:red", label="S < 0 (spheres inwards)")
        ax.axhline(0, color="0.5", lw=0.7)
        ax.set_ylabel(lab + " (spheres)")
        ar_axis(ax, ar)
    axes[0].legend(fontsize=7)
    fig.suptitle("Segregation mechanisms over the flowing layer against AR (Fig. 7)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "Phi_vs_AR.png"), dpi=150)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 3.6))
    c = np.array([r["c"] for r in rows])
    ax.errorbar(ar * 0.98, c, yerr=err(r["sigma_c_covariance"] for r in rows), fmt="o", capsize=3,
                label="σ: Ceres covariance")
    ax.errorbar(ar * 1.02, c, yerr=err(r["sigma_c_bootstrap"] for r in rows), fmt="s", capsize=3,
                label="σ: bootstrap over time blocks")
    ar_axis(ax, ar)
    ax.set_ylabel("drag coefficient c")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "c_vs_AR.png"), dpi=150)
    plt.close(fig)


def fmt(v):
    return "n/a" if v is None else f"{v:.4g}"


def main():
    p = argparse.ArgumentParser(description="cross-AR summary of a sweep")
    p.add_argument("-o", "--out", required=True)
    p.add_argument("--cg", default="cg")
    p.add_argument("--fit", default="fit")
    p.add_argument("runs", nargs="+", help="AR=RUNDIR")
    a = p.parse_args()
    runs = []
    for item in a.runs:
        ar, _, run = item.partition("=")
        try:
            runs.append(load(float(ar), run, a.cg, a.fit))
        except ValueError:
            print(f"sweep_report.py: expected AR=RUNDIR, got '{item}'", file=sys.stderr)
            sys.exit(2)
    rows = sorted((row(r) for r in runs), key=lambda r: r["AR"])
    os.makedirs(a.out, exist_ok=True)
    figures(rows, a.out)
    with open(os.path.join(a.out, "summary.json"), "w") as f:
        json.dump(rows, f, indent=2)
    lines = ["# Sweep over the aspect ratio", "",
             "| AR | S ± sem | ⟨Φ_k⟩ | ⟨Φ_g⟩ | sum | c | σ_c (cov.) | σ_c (boot.) | R² | run |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['AR']:g} | {fmt(r['S'])} ± {fmt(r['S_sem'])} | {fmt(r['Phi_k'])} | {fmt(r['Phi_g'])} | "
                     f"{fmt(r['Phi_sum'])} | {fmt(r['c'])} | {fmt(r['sigma_c_covariance'])} | "
                     f"{fmt(r['sigma_c_bootstrap'])} | {fmt(r['R2'])} | {r['run']} |")
    lines += ["", "Φ means: spheres, over the flowing layer (from cg-summary.json).", "",
              "![S against AR (Fig. 4)](S_vs_AR.png)", "", "![Φ against AR (Fig. 7)](Phi_vs_AR.png)", "",
              "![c against AR](c_vs_AR.png)", ""]
    with open(os.path.join(a.out, "summary.md"), "w") as f:
        f.write("\n".join(lines))
    print(f"sweep_report.py: wrote {a.out}/summary.md ({len(rows)} runs)")


if __name__ == "__main__":
    main()
