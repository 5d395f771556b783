#!/usr/bin/python3
"""Run the benchmark suite and write docs/benchmarks.md with its figures (make bench).

    run.py --build BUILD --out DOCS [--only SECTION]... [--quick] [--threads N] [--list]

Each section (a module of this folder, listed in SECTIONS in run order) makes its measurements
and returns markdown and figures; this script writes OUT/benchmarks.md (a header with the date,
the machine and the commit, then the sections) and the figures under OUT/benchmarks/. With
--only, the named sections are measured anew and the other sections already in OUT/benchmarks.md
are kept as they were, each with the provenance line of the run that measured it. --quick uses
smaller inputs (a check in seconds to a minute; the document says so). Inputs the sections
simulate are cached under BUILD/bench-cache/. Interface: bench/suite/README.md.
Needs Debian's python3-numpy, python3-h5py, python3-matplotlib (/usr/bin/python3).
"""
import argparse
import importlib
import json
import os
import platform
import re
import subprocess
import sys
import time
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from suite import BenchError, Context  # noqa: E402

# The registry: module names in run order. A new section is a module here plus a line here.
SECTIONS = ["cg_settings", "storage", "sim_timestep", "sim_flow", "sim_skin", "sim_solver", "sim_scaling",
            "defaults"]
DECISIONS = "benchmarks/decisions.json"  # under OUT: what each section said about the defaults (ctx.decide)

BEGIN = "<!-- section {name} begin -->"
END = "<!-- section {name} end -->"


def fail(msg):
    print(f"run.py: {msg}", file=sys.stderr)
    sys.exit(2)


def machine():
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    return f"{os.cpu_count()} CPUs (nproc), {model}, {platform.system()} {platform.release()}; load average at start {load}"


def commit():
    try:
        rev = subprocess.run(["git", "-C", HERE, "rev-parse", "--short=10", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", HERE, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
        return rev + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"


def kept_sections(path):
    """The sections of an existing benchmarks.md, name -> text between its markers."""
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        text = f.read()
    found = {}
    for m in re.finditer(r"<!-- section (\S+) begin -->\n(.*?)<!-- section \1 end -->", text, re.S):
        found[m.group(1)] = m.group(2)
    return found


def kept_decisions(path):
    """The decisions file of an earlier run: section -> {'measured': stamp, 'decisions': [...]}."""
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


def run_section(name, ctx, stamp):
    module = importlib.import_module(name)
    ctx.section = name
    ctx.progress("start")
    t = time.monotonic()
    result = module.run(ctx)
    seconds = time.monotonic() - t
    ctx.progress(f"done in {seconds:.0f} s")
    text = (f"## {module.TITLE}\n\n*Measured {stamp}{', quick inputs' if ctx.quick else ''}; "
            f"this section took {seconds:.0f} s.*\n\n{result.markdown.strip()}\n\n")
    return text


def header(args, stamp, rev):
    only = f" --only {' --only '.join(args.only)}" if args.only else ""
    return (
        "# Benchmarks: run time against error\n\n"
        "Written by `make bench` (`bench/suite/run.py`; issue 6); every number and figure below was "
        "measured by the run named in its section's first line. Do not edit by hand: rerun "
        "`make bench` (about the sections and how to add one: bench/suite/README.md).\n\n"
        f"- Last run: {stamp}, `run.py --build {args.build} --out {args.out}{only}"
        f"{' --quick' if args.quick else ''} --threads {args.threads}`\n"
        f"- Machine: {machine()}\n"
        f"- Commit: {rev}\n\n")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--build", required=True, help="the CMake build folder with the executables")
    p.add_argument("--out", required=True, help="folder for benchmarks.md and benchmarks/*.png (docs)")
    p.add_argument("--only", action="append", default=[], metavar="SECTION", help="run only this section (repeatable)")
    p.add_argument("--quick", action="store_true", help="small inputs: a check, not the benchmark")
    p.add_argument("--threads", type=int, default=1, help="threads for every tool run (default 1)")
    p.add_argument("--list", action="store_true", help="print the sections and exit")
    p.add_argument("--storage-reference", metavar="TRAJECTORY",
                   help="storage section: an existing full-precision run (double, frames every 0.01 with contacts "
                        "on every frame) instead of simulating one")
    args = p.parse_args()
    if args.list:
        for name in SECTIONS:
            print(f"{name}: {importlib.import_module(name).TITLE}")
        return 0
    unknown = [s for s in args.only if s not in SECTIONS]
    if unknown:
        fail(f"--only {', '.join(unknown)}: unknown section; known: {', '.join(SECTIONS)}")
    if args.threads < 1:
        fail(f"--threads {args.threads}: must be >= 1")
    if not os.path.isdir(args.build):
        fail(f"--build {args.build}: no such folder (configure and build first: make build)")
    chosen = args.only or SECTIONS
    md_path = os.path.join(args.out, "benchmarks.md")
    kept = kept_sections(md_path) if args.only else {}
    ctx = Context(args.build, args.out, args.quick, args.threads)
    ctx.storage_reference = args.storage_reference
    rev = commit()  # before the sections write their figures
    stamp = f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, commit {rev}"
    ctx.order = SECTIONS
    decisions_path = os.path.join(args.out, DECISIONS)
    ctx.kept_decisions = {n: d for n, d in kept_decisions(decisions_path).items()
                          if args.only and n in kept and n not in chosen}
    parts = {}
    for name in chosen:
        try:
            parts[name] = run_section(name, ctx, stamp)
        except BenchError as e:
            fail(f"section {name}: {e}")
        except Exception:
            traceback.print_exc()
            fail(f"section {name} failed (traceback above)")
    body = header(args, stamp, rev)
    for name in SECTIONS:
        text = parts.get(name, kept.get(name))
        if text is not None:
            body += BEGIN.format(name=name) + "\n" + text + END.format(name=name) + "\n\n"
    decisions = dict(ctx.kept_decisions)
    decisions.update({n: {"measured": stamp, "decisions": ctx.decisions.get(n, [])} for n in parts})
    with open(decisions_path + ".tmp", "w") as f:
        json.dump({n: decisions[n] for n in SECTIONS if n in decisions}, f, indent=1, ensure_ascii=False)
    with open(md_path + ".tmp", "w") as f:
        f.write(body.rstrip() + "\n")
    os.replace(decisions_path + ".tmp", decisions_path)
    os.replace(md_path + ".tmp", md_path)
    ctx.section = None
    ctx.progress(f"wrote {md_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
