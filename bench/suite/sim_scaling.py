"""Section: how the step's cost grows with the drum (R = 8, 15, 30, 60 at the paper's fill), 1 and 2
threads.

Drums at the paper drum's fill (n = 2000 (R/15)² bulk particles, depth 6, AR 1), each filled once
(insert, settle, rotate 40 time units; R = 60: settle at most 40, rotate 10, which keeps its fill
within the hour of make bench) by bench-drum and cached, then timed from that state. Two
threads are timed only when the machine's other core is idle at the start of the section (measured
from /proc/stat); otherwise the section says so and reports one thread.
"""
import os
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import sim_drums  # noqa: E402
from suite import Section, fmt, md_table  # noqa: E402

TITLE = "Simulator: cost against drum size and threads"

FULL = dict(radii=[8.0, 15.0, 30.0, 60.0], warmup={60.0: 10.0}, repeats=2,
            steps={8.0: 10000, 15.0: 4000, 30.0: 1200, 60.0: 300}, settle_max={30.0: 80.0, 60.0: 40.0})
QUICK = dict(radii=[4.0, 5.0], warmup={}, repeats=1, steps={4.0: 200, 5.0: 200}, settle_max={})
WARMUP = 40.0  # rotation before timing (time units), unless FULL["warmup"] says otherwise for a radius
QUICK_WARMUP = 1.0
IDLE_BUSY_CORES = 0.3  # "the other core is idle": less than this many cores busy, sampled over 2 s


def busy_cores(seconds=2.0):
    """Cores busy on the whole machine over `seconds` (from /proc/stat), or None if unreadable."""
    def sample():
        with open("/proc/stat") as f:
            vals = [int(v) for v in f.readline().split()[1:]]
        idle = vals[3] + (vals[4] if len(vals) > 4 else 0)
        return sum(vals), idle
    try:
        t0, i0 = sample()
        time.sleep(seconds)
        t1, i1 = sample()
    except (OSError, ValueError, IndexError):
        return None
    total = t1 - t0
    return (os.cpu_count() or 1) * (1 - (i1 - i0) / total) if total > 0 else None


def run(ctx):
    p = QUICK if ctx.quick else FULL
    busy = busy_cores()
    two = busy is not None and busy < IDLE_BUSY_CORES and not ctx.quick
    thread_counts = [1, 2] if two else [1]
    ctx.progress(f"{'?' if busy is None else f'{busy:.2f}'} cores busy at the start: "
                 f"timing {' and '.join(map(str, thread_counts))} thread(s)")
    results = {}
    for R in p["radii"]:
        sets = sim_drums.drum_sets(R, 1.0)
        for th in thread_counts:
            warmup = p["warmup"].get(R, QUICK_WARMUP if ctx.quick else WARMUP)
            runs = [sim_drums.time_drum(ctx, sets, p["steps"][R], warmup, threads=th,
                                        settle_max=p["settle_max"].get(R), label=f"R {R:g}, {th} thread(s), repeat {k + 1}")
                    for k in range(p["repeats"])]
            results[(R, th)] = min(runs, key=lambda r: r["ms_per_step"])

    md = [f"Drums of depth 6 at the paper drum's fill (n = 2000 (R/15)² bulk spheres, AR 1, e = 0.1, Δt = t_c/50), "
          f"each filled once and cached, then {'the fastest of ' + str(p['repeats']) + ' repeats of ' if p['repeats'] > 1 else ''}"
          "the steps below from that state.\n"]
    rows = []
    for R in p["radii"]:
        for th in thread_counts:
            r = results[(R, th)]
            f = r["fill"]
            state = (f"settled at t = {fmt(f['settle_end_time'])} (KE {fmt(f['settle_end_ke_mgd'], 2)} m g d"
                     + (", settle time cap reached" if f["settle_hit_max"] else "") + f"), then rotated {fmt(f['warmup'])}")
            rows.append([f"{R:g}", str(r["n_bulk"]), str(r["n_wall"]), str(th), fmt(r["ms_per_step"]),
                         fmt(1e3 * r["ms_per_step"] / r["n_bulk"]), f"{r['contacts']:.0f}",
                         fmt(1000.0 * r["neighbour_list_builds"] / r["steps"]), str(r["steps"]),
                         fmt(f["fill_seconds"]), state])
    md.append(md_table(["R", "bulk", "wall", "threads", "ms/step", "µs/step per bulk particle", "contacts per step",
                        "list builds per 1000 steps", "steps timed", "fill (s, once)", "state timed"], rows))
    if not two:
        md.append("\nTwo threads were not timed: "
                  + ("quick inputs." if ctx.quick else
                     f"{'the load could not be read' if busy is None else f'{busy:.2f} cores were busy'} at the start "
                     "of the section (other jobs hold the cores), so a 2-thread figure would measure the sharing, not "
                     "the program. docs/performance.md has 2-thread figures of the paper drum from a quiet period."))

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for th in thread_counts:
        n = [results[(R, th)]["n_bulk"] for R in p["radii"]]
        t = [results[(R, th)]["ms_per_step"] for R in p["radii"]]
        ax.loglog(n, t, "o-", label=f"{th} thread(s)")
    n0, t0 = results[(p["radii"][0], 1)]["n_bulk"], results[(p["radii"][0], 1)]["ms_per_step"]
    nn = [results[(R, 1)]["n_bulk"] for R in p["radii"]]
    ax.loglog(nn, [t0 * x / n0 for x in nn], "k:", label="∝ n (from the smallest)")
    for R in p["radii"]:
        ax.annotate(f"R = {R:g}", (results[(R, 1)]["n_bulk"], results[(R, 1)]["ms_per_step"]), fontsize=8,
                    textcoords="offset points", xytext=(4, -10))
    ax.set_xlabel("bulk particles n")
    ax.set_ylabel("ms per step")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig_path = ctx.figure(fig, "scaling")
    plt.close(fig)
    md.append(f"\n![cost against size]({fig_path})\n")
    per = [1e3 * results[(R, 1)]["ms_per_step"] / results[(R, 1)]["n_bulk"] for R in p["radii"]]
    small, large = results[(p["radii"][0], 1)], results[(p["radii"][-1], 1)]
    cpp = [r["contacts"] / r["n_bulk"] for r in (small, large)]
    lpp = [1000.0 * r["neighbour_list_builds"] / r["steps"] for r in (small, large)]
    md.append(f"\nPer bulk particle the step costs {fmt(min(per))}–{fmt(max(per))} µs on one thread over "
              f"{small['n_bulk']}–{large['n_bulk']} particles: "
              + ("linear in n within 25 %" if max(per) / min(per) < 1.25 else
                 f"a factor {fmt(max(per) / min(per), 2)} between the sizes")
              + f". From the smallest drum to the largest the contacts per particle go from {fmt(cpp[0])} to "
              f"{fmt(cpp[1])} and the list builds per 1000 steps from {fmt(lpp[0])} to {fmt(lpp[1])} (a rebuild is "
              "due as soon as any one particle has moved skin/2, so the fastest grain of the flowing layer sets it).\n")
    return Section(markdown="\n".join(md) + "\n", figures=[fig_path])
