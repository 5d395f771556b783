"""The benchmark suite's small interface: the context a section gets and the Section it returns.

A section is a module of bench/suite/ with `TITLE` (a heading) and `run(ctx) -> Section`. It makes
its own measurements with the helpers below (timed commands, cached simulations), prints a
progress line per measurement with ctx.progress(), saves its figures with ctx.figure(), and
returns markdown without its heading. bench/suite/README.md describes the interface; run.py
runs the sections in the order of its registry.
"""
import dataclasses
import json
import os
import shlex
import subprocess
import sys
import time


class BenchError(RuntimeError):
    """A measurement could not be made (missing binary, a command failed, bad input)."""


@dataclasses.dataclass
class Section:
    markdown: str
    figures: list = dataclasses.field(default_factory=list)  # file names under ctx.figure_dir


@dataclasses.dataclass
class Decision:
    """What a section's measurements say about one default (collected by the `defaults` section)."""
    setting: str     # the key(s) as the user sets them, e.g. "time.dt" or "grid.nx, grid.nz" (tumbler-cg)
    default: str     # the default the section measured against, e.g. "t_c/50"
    value: object    # the same as a number or string, checked against the tools' real defaults
    supported: bool  # the measurements support keeping the default
    finding: str     # the figures that decide it, in a sentence or two


@dataclasses.dataclass
class Timed:
    seconds: float
    stdout: str
    stderr: str


class Context:
    """What a section may use: the build folder, the cache, the output folders, quick mode."""

    def __init__(self, build, out, quick, threads=1):
        self.build = os.path.abspath(build)
        self.out = os.path.abspath(out)
        self.figure_dir = os.path.join(self.out, "benchmarks")
        self.cache = os.path.join(self.build, "bench-cache", "suite-quick" if quick else "suite")
        self.quick = quick
        self.threads = threads
        self.section = None
        self.decisions = {}  # section -> [Decision as dict], filled by decide()
        self.order = []  # the registry's sections in run order (run.py sets it)
        self.kept_decisions = {}  # section -> {"measured", "decisions"}: sections an --only run keeps
        self.t0 = time.monotonic()
        os.makedirs(self.figure_dir, exist_ok=True)
        os.makedirs(self.cache, exist_ok=True)

    # --- binaries ---------------------------------------------------------------------------
    def binary(self, relpath):
        """Absolute path of a built executable, e.g. binary('cgtool/tumbler-cg')."""
        path = os.path.join(self.build, relpath)
        if not os.access(path, os.X_OK):
            raise BenchError(f"{path} is missing or not executable; build it first "
                             f"(make build BUILD={self.build})")
        return path

    @property
    def sim(self):
        return self.binary("simulator/tumbler-sim")

    @property
    def cg(self):
        return self.binary("cgtool/tumbler-cg")

    # --- progress and output ----------------------------------------------------------------
    def progress(self, text):
        elapsed = time.monotonic() - self.t0
        print(f"bench [{elapsed:7.1f} s] {self.section or '-'}: {text}", file=sys.stderr, flush=True)

    def figure(self, fig, name):
        """Save a matplotlib figure as <section>_<name>.png and close it; returns the
        markdown-relative path."""
        import matplotlib.pyplot as plt

        fname = f"{self.section}_{name}.png"
        fig.savefig(os.path.join(self.figure_dir, fname), dpi=110, bbox_inches="tight")
        plt.close(fig)
        return f"benchmarks/{fname}"

    def decide(self, setting, default, value, supported, finding):
        """Record what this section's measurements say about a default (docs/benchmarks.md's
        "Defaults" section lists every one)."""
        d = Decision(setting, default, value, bool(supported), finding)
        self.decisions.setdefault(self.section, []).append(dataclasses.asdict(d))

    def scratch(self, *parts):
        """A folder for this section's throw-away outputs (kept in the cache for inspection)."""
        path = os.path.join(self.cache, self.section or "none", "scratch", *parts)
        os.makedirs(path, exist_ok=True)
        return path

    # --- running things ---------------------------------------------------------------------
    def run_timed(self, cmd, env=None):
        """Run a command (list of strings) on self.threads threads; wall time in seconds."""
        full_env = dict(os.environ, OMP_NUM_THREADS=str(self.threads), **(env or {}))
        t = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=full_env)
        seconds = time.perf_counter() - t
        if p.returncode != 0:
            tail = "\n".join((p.stderr or p.stdout).strip().splitlines()[-15:])
            raise BenchError(f"command failed (exit {p.returncode}): {shlex.join(cmd)}\n{tail}")
        return Timed(seconds, p.stdout, p.stderr)

    def cached_simulation(self, name, args):
        """A tumbler-sim run folder made once with `args` and reused while the arguments are the
        same (the key is the argument list, kept in args.json). Returns (folder, info) with info
        {'args', 'seconds', 'created'}; 'seconds' is the wall time of the run that made it."""
        folder = os.path.join(self.cache, "sim", name)
        key_path = os.path.join(folder, "args.json")
        if os.path.exists(key_path):
            with open(key_path) as f:
                info = json.load(f)
            if info.get("args") == args and os.path.exists(os.path.join(folder, "trajectory.h5")):
                self.progress(f"cached simulation {name} ({folder})")
                return folder, info
        if os.path.exists(folder):
            for entry in os.listdir(folder):  # a changed or interrupted run: start afresh
                p = os.path.join(folder, entry)
                if os.path.isfile(p):
                    os.remove(p)
        os.makedirs(folder, exist_ok=True)
        cmd = [self.sim, *args, "-j", str(self.threads), "-q", "-o", folder]
        self.progress(f"simulating {name} once (cached afterwards): {shlex.join(cmd[1:])}")
        run = self.run_timed(cmd)
        info = {"args": args, "seconds": round(run.seconds, 2),
                "created": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
        with open(key_path, "w") as f:
            json.dump(info, f, indent=1)
        self.progress(f"simulated {name} in {run.seconds:.1f} s")
        return folder, info


def md_table(header, rows):
    """A markdown table from a header list and rows of already formatted cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def finish(ctx, md, fig, name, caption, tail):
    """The usual end of a section: its figure laid out, saved and linked after the markdown lines
    `md`, then `tail` (the verdict); returns the Section."""
    fig.tight_layout()
    path = ctx.figure(fig, name)
    md += [f"\n![{caption}]({path})\n", tail]
    return Section(markdown="\n".join(md) + "\n", figures=[path])


def fmt(x, digits=3):
    """A number for a table: significant digits, scientific where small or large."""
    if x is None:
        return "–"
    x = float(x)
    if x != x:
        return "nan"
    if x == 0:
        return "0"
    if 1e-3 <= abs(x) < 1e4:
        return f"{x:.{digits}g}"
    return f"{x:.{max(digits - 1, 1)}e}"
