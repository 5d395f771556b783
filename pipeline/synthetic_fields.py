#!/usr/bin/python3
"""Write a synthetic fields file (docs/fields-format.md layout) and cg-summary.json with a known
drag coefficient, to exercise tumbler-fit and the report without running tumbler-cg.

The fields satisfy the balances of the percolation model exactly (docs/fit.md): phi^e = 1 - phi^s,
f^{k,e} = 1 - f^{k,s}, f^{c,e} = 1 - f^{c,s}, Phi^e = -Phi^s, and the percolation velocities are
w^nu = (Phi_k^nu + Phi_g^nu) / (c phi^nu) plus Gaussian noise per time block, so that
sum_nu rho^nu (u^nu - u) = 0. The window's fields are the mean of the blocks'.

Usage: synthetic_fields.py OUTDIR [--c 2.0] [--noise 2e-3] [--blocks 10] [--seed 1] [--n 60]
"""
import argparse
import json
import os

import h5py
import numpy as np


def build(args):
    R = 15.0
    n = args.n
    x = -R + (np.arange(n) + 0.5) * 2 * R / n
    z = -R + (np.arange(n) + 0.5) * 2 * R / n
    X, Z = np.meshgrid(x, z)  # shape [nz, nx]
    tilt = np.radians(25.0)
    depth = -(X * np.sin(tilt) + Z * np.cos(tilt))
    r = np.hypot(X, Z)
    bed = (r < R) & (depth > 0)
    flowing = bed & (depth < 4.0) & (r < 0.9 * R)
    nan = np.where(bed, 1.0, np.nan)

    rho = 0.6 * nan
    # spheres gather in the core (distance from the bed's centre of circulation)
    core = np.hypot(X + 4.0 * np.sin(tilt), Z + 4.0 * np.cos(tilt))
    phi_s = (0.5 + 0.25 * np.tanh((6.0 - core) / 2.0)) * nan
    fk_s = np.clip(phi_s + 0.08 * phi_s * (1 - phi_s), 0, 1)
    fc_s = np.clip(phi_s - 0.05 * phi_s * (1 - phi_s), 0, 1)
    speed = np.where(flowing, 0.5 * (1 - depth / 4.0) + 0.05, 0.1 * r / R + 0.01) * nan
    tx, tz = np.cos(tilt), -np.sin(tilt)
    u = np.stack([speed * tx, 0 * speed, speed * tz], axis=-1)
    normal = np.stack([tz * nan, 0 * nan, -tx * nan], axis=-1)  # n = y^ x u/|u|
    g_n = -1.0 * normal[..., 2]  # g = (0, 0, -1)
    grad_sk = 0.02 * np.cos(0.3 * X) * nan
    Phi_k = (fc_s - fk_s) * grad_sk
    Phi_g = (phi_s - fc_s) * g_n
    rng = np.random.default_rng(args.seed)
    nb = max(args.blocks, 1)
    w_blocks = [(Phi_k + Phi_g + rng.normal(0, args.noise, X.shape)) / (args.c * phi_s) for _ in range(nb)]
    w_s = np.mean(w_blocks, axis=0)

    def constituent(phi, fk, fc, w, pk, pg):
        vel = u + w[..., None] * normal
        return {"density": rho * phi, "volume_fraction": phi, "solid_fraction": rho * phi,
                "velocity": vel, "momentum": (rho * phi)[..., None] * vel,
                "stress_fraction_kinetic": fk, "stress_fraction_contact": fc,
                "percolation_velocity": w, "Phi_k": pk, "Phi_g": pg}

    def pair(w):
        return {"spheres": constituent(phi_s, fk_s, fc_s, w, Phi_k, Phi_g),
                "spheroids": constituent(1 - phi_s, 1 - fk_s, 1 - fc_s, -phi_s * w / (1 - phi_s), -Phi_k, -Phi_g)}

    fields = pair(w_s)
    fields["bulk"] = {"density": rho, "volume_fraction": nan, "velocity": u, "momentum": rho[..., None] * u,
                      "normal": normal, "g_n": g_n, "flowing": flowing.astype(np.int32)}
    blocks = [pair(w) for w in w_blocks] if args.blocks > 0 else []
    return x, z, fields, blocks, flowing, phi_s


def write(args):
    os.makedirs(args.outdir, exist_ok=True)
    x, z, fields, blocks, flowing, phi_s = build(args)
    path = os.path.join(args.outdir, "fields.h5")
    with h5py.File(path, "w") as f:
        f.attrs["format_version"] = np.array([1, 0], dtype=np.int32)
        f.attrs["creator"] = "synthetic_fields.py (pipeline/)"
        f["grid/x"], f["grid/z"] = x, z
        f["grid"].attrs["coordinates"] = "xz"
        f["grid"].attrs["gravity"] = np.array([0.0, 0.0, -1.0])
        for c, group in fields.items():
            for k, v in group.items():
                f[f"fields/{c}/{k}"] = v
        f.create_group("blocks").attrs["count"] = np.int32(len(blocks))
        for b, bf in enumerate(blocks):
            for c, group in bf.items():
                for k in ("volume_fraction", "percolation_velocity", "Phi_k", "Phi_g"):
                    f[f"blocks/{b}/fields/{c}/{k}"] = group[k]
        S = np.array([0.21, 0.25, 0.23])
        f["segregation/S"] = S
        f["segregation"].attrs["mean"] = S.mean()
        f["segregation"].attrs["sem"] = S.std(ddof=1) / np.sqrt(len(S))
    fl = flowing.astype(bool)
    summary = {
        "S": {"per_half_rotation": S.tolist(), "mean": float(S.mean()), "sem": float(S.std(ddof=1) / np.sqrt(3))},
        "Phi_k_mean": {c: float(np.nanmean(fields[c]["Phi_k"][fl])) for c in ("spheres", "spheroids")},
        "Phi_g_mean": {c: float(np.nanmean(fields[c]["Phi_g"][fl])) for c in ("spheres", "spheroids")},
        "synthetic": {"c": args.c, "noise": args.noise, "blocks": args.blocks, "seed": args.seed},
    }
    with open(os.path.join(args.outdir, "cg-summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print(f"wrote {path} and cg-summary.json (c = {args.c}, {int(fl.sum())} flowing points)")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("outdir")
    p.add_argument("--c", type=float, default=2.0)
    p.add_argument("--noise", type=float, default=2e-3)
    p.add_argument("--blocks", type=int, default=10)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--n", type=int, default=60)
    write(p.parse_args())
