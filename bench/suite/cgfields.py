"""Running tumbler-cg and reading the fields the benchmark compares (docs/fields-format.md).

The compared quantities of one CG run (constituent "spheres"; the spheroids' φ, Φ_k and Φ_g are
determined by the spheres' ones, since Σ_ν φ^ν = 1 and Σ_ν Φ^ν = 0 at every point):
  phi    φ^spheres, the spheres' volume fraction
  sigma  the bulk stress σ^c + σ^k (tensor; its mean is the pressure tr σ / 3)
  Phi_k  Φ_k^spheres,  Phi_g  Φ_g^spheres
  S      the segregation index per half rotation, its mean and sem
"""
import json
import os

import h5py
import numpy as np

import metrics
from suite import BenchError

FIELDS = ["phi", "sigma", "Phi_k", "Phi_g"]
LABEL = {"phi": "φ", "sigma": "σ", "Phi_k": "Φ_k", "Phi_g": "Φ_g"}


def run_cg(ctx, trajectory, outdir, sets):
    """tumbler-cg on ctx.threads threads with --set options {key: value}; (seconds, summary dict)."""
    cmd = [ctx.cg, trajectory, "-o", outdir, "-q", "-j", str(ctx.threads)]
    for k, v in sets.items():
        cmd += ["--set", f"{k}={v}"]
    timed = ctx.run_timed(cmd)
    with open(os.path.join(outdir, "cg-summary.json")) as f:
        summary = json.load(f)
    return timed.seconds, summary


def _need(f, path):
    if path not in f:
        raise BenchError(f"{f.filename}: missing '{path}' (docs/fields-format.md)")
    return f[path][()]


def _quantities(f, prefix):
    group = f"{prefix}fields"
    sigma = _need(f, f"{group}/bulk/contact_stress") + _need(f, f"{group}/bulk/kinetic_stress")
    return {
        "phi": _need(f, f"{group}/spheres/volume_fraction"),
        "sigma": sigma,
        "Phi_k": _need(f, f"{group}/spheres/Phi_k"),
        "Phi_g": _need(f, f"{group}/spheres/Phi_g"),
        "flowing": _need(f, f"{group}/bulk/flowing").astype(bool),
    }


def load(outdir):
    """The compared quantities of a CG output folder, and those of its time blocks if any."""
    path = os.path.join(outdir, "fields.h5")
    with h5py.File(path, "r", locking=False) as f:
        q = _quantities(f, "")
        q["x"] = _need(f, "grid/x")
        q["z"] = _need(f, "grid/z")
        q["S"] = np.atleast_1d(_need(f, "segregation/S")).astype(float)
        q["S_mean"] = float(f["segregation"].attrs["mean"])
        sem = float(f["segregation"].attrs["sem"])
        q["S_sem"] = sem if np.isfinite(sem) else None
        q["frames"] = int(f["cg"].attrs["frames"])
        n_blocks = int(f["blocks"].attrs["count"]) if "blocks" in f else 0
        q["blocks"] = [_quantities(f, f"blocks/{b}/") for b in range(n_blocks)]
    return q


def pressure(sigma):
    return np.trace(sigma, axis1=-2, axis2=-1) / 3.0


def flowing_means(q):
    """Means over the run's own flowing layer: φ, pressure, Φ_k, Φ_g."""
    m = q["flowing"]
    return {"phi": metrics.masked_mean(q["phi"], m), "sigma": metrics.masked_mean(pressure(q["sigma"]), m),
            "Phi_k": metrics.masked_mean(q["Phi_k"], m), "Phi_g": metrics.masked_mean(q["Phi_g"], m)}


def layer_rms(q):
    """RMS of each compared scalar over the run's flowing layer (σ: the pressure): the scale of the
    mean errors, which stays finite where a mean is near 0 (⟨Φ_k⟩ often is)."""
    m = q["flowing"]
    vals = {"phi": q["phi"], "sigma": pressure(q["sigma"]), "Phi_k": q["Phi_k"], "Phi_g": q["Phi_g"]}
    return {n: float(np.sqrt(metrics.masked_mean(v * v, m))) for n, v in vals.items()}


def same_grid(a, b):
    return len(a["x"]) == len(b["x"]) and len(a["z"]) == len(b["z"]) and \
        np.allclose(a["x"], b["x"]) and np.allclose(a["z"], b["z"])


def ref_on_grid_of(q, ref):
    """The reference's compared fields and flowing layer at the grid points of run q: the same
    arrays when the grids agree, else bilinear from the (finer) reference grid, so that the error
    is that of the values q itself has at its points (the fit's residuals live there)."""
    if same_grid(q, ref):
        return ref
    moved = {n: metrics.bilinear(ref[n], ref["x"], ref["z"], q["x"], q["z"]) for n in FIELDS}
    flowing = metrics.bilinear(ref["flowing"].astype(float), ref["x"], ref["z"], q["x"], q["z"])
    moved["flowing"] = np.nan_to_num(flowing, nan=0.0) >= 0.5
    return moved


def errors(q, ref):
    """Errors of run q against the reference run: field RMS relative errors over the reference's
    flowing layer at q's grid points (the reference interpolated there where the grids differ),
    errors of the flowing-layer means (each run's own layer) relative to the reference's RMS over
    its layer, and the absolute error of the mean S."""
    r = ref_on_grid_of(q, ref)
    out = {f"rms_{n}": metrics.rel_rms(q[n], r[n], r["flowing"]) for n in FIELDS}
    mq, mr = flowing_means(q), flowing_means(ref)
    scale = layer_rms(ref)
    out.update({f"mean_{n}": abs(mq[n] - mr[n]) / scale[n] for n in FIELDS})
    out["S"] = abs(q["S_mean"] - ref["S_mean"])
    return out


def half_window_noise(q):
    """Sampling noise of the run's window mean from its two time blocks (blocks = 2), in the same
    norms as errors(): field RMS over the layer, relative mean difference / 2, and the sem of S."""
    if len(q["blocks"]) != 2:
        raise BenchError("half_window_noise needs a run with blocks = 2")
    a, b = q["blocks"]
    mask = q["flowing"]
    out = {f"rms_{n}": metrics.half_difference_noise(a[n], b[n], q[n], mask) for n in FIELDS}
    ma, mb = flowing_means(a), flowing_means(b)
    scale = layer_rms(q)
    out.update({f"mean_{n}": 0.5 * abs(ma[n] - mb[n]) / scale[n] for n in FIELDS})
    out["S"] = q["S_sem"]
    return out
