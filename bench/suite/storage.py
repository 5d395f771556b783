"""Section: how the trajectory is stored (the streams' intervals, output.precision, output.decimals)
against its size, the time to write and read it, and the change of the CG fields, S and c.

One full-precision run (double, a particle and a contact frame every 0.01) is the reference. Each
variant is the same run written again by tumbler-sim's own writer (bench/recode_trajectory.cpp),
with fewer frames and/or rounded values, so the variants differ from the reference by their
storage only, never by the simulation. Every file is coarse-grained with cgtool's defaults and
blocks = 2; the field errors against the reference are compared with the reference's sampling
noise (its two half windows), in the norms of the cg_settings section (cgfields.errors), and
added in quadrature to it: the rise of the uncertainty is sqrt(1 + (error / noise)^2) - 1. The
drag fit (tumbler-fit, the pipeline's options) runs on every CG output.
"""
import json
import os
import subprocess
import tomllib

import h5py
import numpy as np

import cgfields
from suite import BenchError, Section, fmt, md_table

TITLE = "Trajectory storage: frame intervals and precision against size, time and error"

# The paper drum at AR 2.5 (the default pipeline run) with the full record; the default (quick:
# a small drum) otherwise. No tracks: the variants add their own from the particle frames.
FULL_OUTPUT = ["--set", "output.precision=double", "--set", "output.interval=0.01", "--set", "output.tracks_interval=0"]
FULL = dict(sim=["--ar", "2.5"] + FULL_OUTPUT, radius=15.0, turns_tracks=5.0)
QUICK = dict(sim=["--ar", "2.5", "--set", "drum.radius=6", "--set", "drum.n_spheres=80", "--set", "drum.n_spheroids=80",
                  "--set", "drum.rotations=0.25", "--set", "drum.output_rotations=0.1"] + FULL_OUTPUT,
             radius=6.0, turns_tracks=0.35)
DT = 0.01  # the reference's frame interval
# The reference's CG (cgtool's defaults, blocks = 2) is also the record of tumbler-cg's defaults
# for the defaults section.
REFERENCE_CG = "reference"
# label, particle frame every k reference frames, contact frame every m, precision, decimals
VARIANTS = [
    ("double, 0.02", 2, 2, "double", 0),
    ("double, 0.03", 3, 3, "double", 0),
    ("double, 0.05", 5, 5, "double", 0),
    ("double, 0.1", 10, 10, "double", 0),
    ("single, 0.03", 3, 3, "single", 0),
    ("fixed 2, 0.03", 3, 3, "fixed", 2),
    ("fixed 3, 0.03", 3, 3, "fixed", 3),
    ("fixed 4, 0.03", 3, 3, "fixed", 4),
    ("fixed 2, 0.04", 4, 4, "fixed", 2),
    ("fixed 3, 0.05", 5, 5, "fixed", 3),
    ("fixed 3, 0.03 / contacts 0.06", 3, 6, "fixed", 3),
]
# The fixed-precision variants also write tracks, on every other particle frame (the default).
FIT = ["--loss", "huber", "--loss-scale", "1.345", "--bootstrap", "200", "--seed", "1"]  # the pipeline's
STREAMS = {"particles": ["particles/bulk", "observables"], "contacts": ["contacts"], "tracks": ["particles/tracks"]}


def stream_bytes(path):
    """Bytes stored per stream (the datasets' storage, without HDF5's metadata) and frames per stream."""
    out = {}
    with h5py.File(path, "r", locking=False) as f:
        for name, groups in STREAMS.items():
            total = 0

            def add(_, obj):
                nonlocal total
                if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None:
                    total += obj.id.get_storage_size()
            for g in groups:
                if g in f:
                    f[g].visititems(add)
            step = {"particles": "particles/bulk/position/step", "contacts": "contacts/step",
                    "tracks": "particles/tracks/position/step"}[name]
            frames = f[step].shape[0] if step in f else 0
            out[name] = {"bytes": total, "frames": frames}
    return out


def recode(ctx, ref, out, every, contacts_every, precision, decimals, tracks_every=0):
    cmd = [ctx.binary("bench/recode-trajectory"), ref, out, "--every", str(every), "--contacts-every",
           str(contacts_every), "--precision", precision, "--decimals", str(decimals), "--tracks-every",
           str(tracks_every)]
    return json.loads(ctx.run_timed(cmd).stdout.strip().splitlines()[-1])


def fit(ctx, cg_out):
    out = os.path.join(cg_out, "fit")
    ctx.run_timed([ctx.binary("fit/tumbler-fit"), os.path.join(cg_out, "fields.h5"), "-o", out, "-q"] + FIT)
    with open(os.path.join(out, "fit.json")) as f:
        return json.load(f)


def measure(ctx, label, traj, folder=None):
    out = ctx.scratch(folder or "cg-" + label.replace(" ", "_").replace(",", "").replace("/", ""))
    seconds, summary = cgfields.run_cg(ctx, traj, out, {"blocks": 2})
    q = cgfields.load(out)
    ctx.progress(f"{label}: CG of {q['frames']} frames in {seconds:.1f} s")
    return {"label": label, "cg_seconds": seconds, "summary": summary, "q": q, "fit": fit(ctx, out),
            "traj": traj}


def default_label(ctx):
    """The variant that tumbler-sim's default output keys write (from --print-scene)."""
    p = subprocess.run([ctx.sim, "--print-scene"], capture_output=True, text=True)
    if p.returncode != 0:
        raise BenchError(f"tumbler-sim --print-scene failed (exit {p.returncode}): {p.stderr.strip()[-500:]}")
    o = tomllib.loads(p.stdout)["output"]
    label = f"{o['precision']}{' ' + str(o['decimals']) if o['precision'] == 'fixed' else ''}, {o['interval']:g}"
    if o.get("contacts_interval", o["interval"]) != o["interval"] or label not in [v[0] for v in VARIANTS]:
        raise BenchError(f"tumbler-sim's default output ({label}, contacts every {o.get('contacts_interval')}) is "
                         "not among the variants measured; add it to VARIANTS")
    return label, o


def run(ctx):
    setup = QUICK if ctx.quick else FULL
    default, _ = default_label(ctx)
    reference = getattr(ctx, "storage_reference", None)
    if reference:
        if not os.path.exists(reference):
            raise BenchError(f"--storage-reference {reference}: no such file")
        with h5py.File(reference, "r", locking=False) as f:
            version = ".".join(str(v) for v in f["tumbler"].attrs["format_version"])
            creator = f["h5md/creator"].attrs["version"]
            creator = creator.decode() if isinstance(creator, bytes) else str(creator)
        ref_info = {"given": reference, "format": version, "creator": creator}
    else:
        folder, ref_info = ctx.cached_simulation("storage-reference", setup["sim"])
        reference = os.path.join(folder, "trajectory.h5")
    ref = measure(ctx, "double, 0.01 (reference)", reference, REFERENCE_CG)
    ref["bytes"] = os.path.getsize(reference)
    ref["streams"] = stream_bytes(reference)
    noise = cgfields.half_window_noise(ref["q"])
    runs = []
    for label, every, cevery, precision, decimals in VARIANTS:
        path = os.path.join(ctx.scratch("files"), label.replace(" ", "_").replace(",", "").replace("/", "") + ".h5")
        tracks = 2 * every if precision == "fixed" else 0
        written = recode(ctx, reference, path, every, cevery, precision, decimals, tracks)
        r = measure(ctx, label, path)
        r.update(written=written, bytes=os.path.getsize(path), streams=stream_bytes(path), every=every, cevery=cevery)
        r["err"] = cgfields.errors(r["q"], ref["q"])
        r["rise"] = {n: float(np.sqrt(1 + (r["err"][f"rms_{n}"] / noise[f"rms_{n}"]) ** 2) - 1) for n in cgfields.FIELDS}
        r["rise"]["S"] = float(np.sqrt(1 + (r["err"]["S"] / noise["S"]) ** 2) - 1) if noise["S"] else float("nan")
        runs.append(r)
        os.remove(path)  # keep the cache small; the numbers are in hand
    return Section(describe(ctx, setup, ref, ref_info, noise, runs, default))


def per_frame(r, stream):
    s = r["streams"][stream]
    return s["bytes"] / s["frames"] if s["frames"] else float("nan")


def describe(ctx, setup, ref, ref_info, noise, runs, default):
    frames = ref["streams"]["particles"]["frames"]
    if "given" in ref_info:  # --storage-reference
        made = (f"the run given with `--storage-reference` (`{ref_info['given']}`, trajectory format "
                f"{ref_info['format']}, tumbler {ref_info['creator']}; the default paper drum at AR 2.5, whose "
                "simulation does not depend on the output keys)")
    else:
        made = f"`tumbler-sim {' '.join(setup['sim'])}`"
    md = (f"**Input.** One full-precision run, {made} ({frames} frames every {DT:g} with contacts, "
          f"{fmt(ref['bytes'] / 1e9, 3)} GB), the reference. Every variant is that run written again by tumbler-sim's "
          "own writer (`recode-trajectory`: every k-th frame as a particle frame, every m-th as a contact frame, the "
          "values stored in double, single, or rounded to d decimal places in the encoding of HDF5's scale-offset "
          "filter), so the "
          "variants differ by their storage only. Each file is coarse-grained with cgtool's defaults (60², Lucy "
          "c = 1) and blocks = 2, and fitted with the pipeline's options. Label: precision, particle interval "
          "(/ contact interval where it differs).\n\n")
    header = ["file", "size (GB)", "particle frame (kB)", "contact frame (kB)", "write (ms / particle frame)",
              "tumbler-cg (s)", "tumbler-cg (ms / frame)"]
    rows = [[ref["label"], fmt(ref["bytes"] / 1e9, 3), fmt(per_frame(ref, "particles") / 1e3, 3),
             fmt(per_frame(ref, "contacts") / 1e3, 3), "–", fmt(ref["cg_seconds"], 3),
             fmt(1e3 * ref["cg_seconds"] / ref["q"]["frames"], 3)]]
    for r in runs:
        rows.append([r["label"], fmt(r["bytes"] / 1e9, 3), fmt(per_frame(r, "particles") / 1e3, 3),
                     fmt(per_frame(r, "contacts") / 1e3, 3), fmt(r["written"]["write_ms_per_particle_frame"], 3),
                     fmt(r["cg_seconds"], 3), fmt(1e3 * r["cg_seconds"] / r["q"]["frames"], 3)])
    md += md_table(header, rows) + "\n\n"
    md += ("*Write* is the time in the writer (holding the frames, compressing and writing whole chunks) per "
           "particle frame written, contacts and tracks included; *tumbler-cg* the wall time of the whole CG "
           "(reading, depositing, deriving, writing the fields) on 1 thread.\n\n")
    md += ("**Change against the reference, in units of its sampling noise** (relative RMS over the flowing layer, "
           "spheres, cg_settings' norms; noise from the reference's two half windows: "
           + ", ".join(f"{cgfields.LABEL[n]} {fmt(noise[f'rms_{n}'], 2)}" for n in cgfields.FIELDS)
           + f", S sem {fmt(noise['S'], 2)}). The last column: how much the worst field's uncertainty rises when "
           "this change is added in quadrature to the noise.\n\n")
    header = ["file"] + [f"{cgfields.LABEL[n]}" for n in cgfields.FIELDS] + ["S", "S (value)", "c", "worst rise"]
    ref_c = ref["fit"]
    rows = [[ref["label"]] + ["0"] * 5 + [fmt(ref["q"]["S_mean"], 4), c_text(ref_c), "0"]]
    for r in runs:
        e = r["err"]
        worst = max(r["rise"][n] for n in cgfields.FIELDS)
        rows.append([r["label"]] + [fmt(e[f"rms_{n}"] / noise[f"rms_{n}"], 2) for n in cgfields.FIELDS]
                    + [fmt(e["S"] / noise["S"], 2) if noise["S"] else "–", fmt(r["q"]["S_mean"], 4), c_text(r["fit"]),
                       f"{fmt(100 * worst, 2)} %"])
    md += md_table(header, rows) + "\n\n"
    md += verdict(ctx, setup, ref, runs, default)
    return md


def c_text(f):
    c = f.get("c")
    if c is None:
        return "–"
    return f"{fmt(c, 3)} (at its bound)" if f.get("c_at_bound") else fmt(c, 3)


def verdict(ctx, setup, ref, runs, default):
    d = next(r for r in runs if r["label"] == default)
    _, o = default_label(ctx)
    worst = max(d["rise"][n] for n in cgfields.FIELDS)
    turn = 2 * np.pi / np.sqrt(0.01 / setup["radius"])
    track_frames = setup["turns_tracks"] * turn / o["tracks_interval"]
    tracks_gb = per_frame(d, "tracks") * track_frames / 1e9
    run_gb = (d["bytes"] - d["streams"]["tracks"]["bytes"]) / 1e9 + tracks_gb
    md = (f"**Defaults.** `{default}` (tumbler-sim's default output keys) raises "
          f"the worst field's uncertainty by {fmt(100 * worst, 2)} % and moves S by {fmt(d['err']['S'], 2)}; its "
          f"particle and contact streams take "
          f"{fmt((d['bytes'] - d['streams']['tracks']['bytes']) / 1e9, 3)} GB, and the default track stream (positions "
          f"every {o['tracks_interval']:g} over the last {setup['turns_tracks']:g} turns: "
          f"{fmt(per_frame(d, 'tracks') / 1e3, 3)} kB a frame, "
          f"{track_frames:.0f} frames) {fmt(tracks_gb, 3)} GB: about {fmt(run_gb, 3)} GB a run, against "
          f"{fmt(ref['bytes'] / 1e9, 3)} GB for the full record. ")
    supported = worst <= 0.01
    md += ("That is within the 1 % the storage may add. " if supported else
           "That is more than the 1 % the storage may add: **the defaults need a finer interval or more decimals.** ")
    md += ("`output.precision = \"double\"` with `output.interval = 0.01` keeps the full record.\n")
    ctx.decide("output.precision", f'"{o["precision"]}"', o["precision"], supported,
               f"{default}: worst field uncertainty +{fmt(100 * worst, 2)} %, about {fmt(run_gb, 3)} GB a paper run "
               f"against {fmt(ref['bytes'] / 1e9, 3)} GB in full")
    ctx.decide("output.interval", f"{o['interval']:g}", o["interval"], supported,
               f"{default}: worst field uncertainty +{fmt(100 * worst, 2)} % against every 0.01")
    return md
