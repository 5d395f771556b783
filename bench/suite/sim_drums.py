"""Drums for the simulator sections (sim_timestep, sim_flow, sim_skin, sim_solver, sim_scaling): the scene overrides of a
drum at the paper's fill scaled to radius R, and a timed run of bench-drum (bench/bench_drum.cpp)
from its cached filled state.

The paper drum (R = 15, depth 6) holds 2000 bulk particles; at the same fill the count grows with
the cross-section, n = 2000 (R/15)², half spheres and half spheroids (the scene's two species).
bench-drum fills a drum once (insert, settle, rotate --warmup) and keeps the state in
<cache>/drum/, keyed by the overrides; the sections share these fills.
"""
import json
import shlex

from suite import BenchError

PAPER_RADIUS, PAPER_N = 15.0, 2000


def paper_fill_count(radius):
    """Bulk particles of a drum of this radius at the paper drum's fill (∝ R²)."""
    return int(round(PAPER_N * (radius / PAPER_RADIUS) ** 2))


def drum_sets(radius, ar, n=None):
    """The --set overrides of a drum of radius R at the paper's fill (or n particles), AR `ar`."""
    n = paper_fill_count(radius) if n is None else n
    return [f"drum.radius={radius:g}", f"drum.n_spheres={n - n // 2}", f"drum.n_spheroids={n // 2}",
            f"drum.aspect_ratio={ar:g}"]


def time_drum(ctx, sets, steps, warmup, threads=None, skin=None, rebuild=None, dt_fraction=None, settle_max=None,
              solver_tolerance=None, trajectory=None, frame_interval=None, label=""):
    """Time `steps` steps of the drum; the fill is cached. Returns bench-drum's JSON with the wall
    time of the whole command added ('command_seconds': the fill too when it was made now)."""
    cmd = [ctx.binary("bench/bench-drum"), "--cache", f"{ctx.cache}/drum", "--steps", str(steps),
           "--warmup", f"{warmup:g}", "--threads", str(threads or ctx.threads)]
    for s in sets:
        cmd += ["--set", s]
    if skin is not None:
        cmd += ["--skin", f"{skin:g}"]
    if rebuild is not None:
        cmd += ["--rebuild", rebuild]
    if dt_fraction is not None:
        cmd += ["--dt-fraction", f"{dt_fraction:g}"]
    if settle_max is not None:
        cmd += ["--settle-max", f"{settle_max:g}"]
    if solver_tolerance is not None:
        cmd += ["--solver-tolerance", f"{solver_tolerance:g}"]
    if trajectory is not None:
        cmd += ["--trajectory", trajectory, "--frame-interval", f"{frame_interval:g}"]
    t = ctx.run_timed(cmd)  # bench-drum sets its OpenMP threads from --threads
    lines = [ln for ln in t.stdout.strip().splitlines() if ln.startswith("{")]
    if not lines:
        raise BenchError(f"no JSON line from {shlex.join(cmd)}:\n{t.stdout[-2000:]}\n{t.stderr[-2000:]}")
    out = json.loads(lines[-1])
    out["command_seconds"] = t.seconds
    fill = out["fill"]
    ctx.progress(f"{label}: {out['ms_per_step']:.3f} ms/step, {out['n_bulk']} bulk, "
                 f"{out['neighbour_list_builds']} list builds in {steps} steps"
                 + ("" if out["from_cache"] else f" (filled now in {fill['fill_seconds']:.0f} s)"))
    return out


def failed_drum(ctx, sets, steps, warmup, **kw):
    """Like time_drum, but a run stopped by the simulator's stability guard returns
    {'failed': message} instead of raising (a time step too large for the drum)."""
    try:
        return time_drum(ctx, sets, steps, warmup, **kw)
    except BenchError as e:
        text = str(e)
        if "timed steps failed" not in text:
            raise
        msg = text[text.index("timed steps failed"):].splitlines()[0]
        ctx.progress(f"{kw.get('label', '')}: {msg[:160]}")
        return {"failed": msg}
