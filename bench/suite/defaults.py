"""Section: the defaults in one place, and what this run's measurements say about each.

Every section that measures a setting records, with ctx.decide(), the default it measured against,
whether its figures support keeping it, and the figures that decide it. This section, run last,
lists them together, and checks that the default each section measured against is the default the
tools really have: the simulator's from `tumbler-sim --print-scene` (the built-in paper drum), the
coarse-graining's from tumbler-cg's resolved options (recorded by a run without options, the
storage section's reference) and from pipeline/cg.toml (what `make pipeline` uses). A mismatch stops the
run: the section's verdict would be about a setting nobody uses.
"""
import json
import os
import subprocess
import tomllib

from suite import BenchError, Section, md_table

TITLE = "Defaults, and why"

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))


def simulator_defaults(ctx):
    p = subprocess.run([ctx.sim, "--print-scene"], capture_output=True, text=True)
    if p.returncode != 0:
        raise BenchError(f"tumbler-sim --print-scene failed (exit {p.returncode}): {p.stderr.strip()[-500:]}")
    scene = tomllib.loads(p.stdout)
    return {
        "time.dt": round(scene["contact"]["collision_time"] / scene["time"]["dt"]),  # K of t_c/K
        "time.skin": scene["time"]["skin"],
        "time.rebuild": scene["time"]["rebuild"],
        "contact.solver_tolerance": scene["contact"]["solver_tolerance"],
        "contact.solver_max_iterations": scene["contact"]["solver_max_iterations"],
        "output.precision": scene["output"]["precision"],
        "output.interval": scene["output"]["interval"],
    }


CG_KEYS = {"stride": ("stride",), "grid.nx, grid.nz": ("grid", "nx"), "kernel.type": ("kernel", "type"),
           "kernel.width": ("kernel", "width")}


def cg_defaults(ctx):
    """tumbler-cg's built-in defaults (from a run given no options) and pipeline/cg.toml's."""
    summary = os.path.join(ctx.cache, "storage", "scratch", "reference", "cg-summary.json")
    if not os.path.exists(summary):
        raise BenchError(f"{summary} is missing: the storage section's CG run of its reference (no options but "
                         "blocks) records tumbler-cg's defaults; run it first (--only storage --only defaults)")
    with open(summary) as f:
        opts = json.load(f)["options"]
    with open(os.path.join(REPO, "pipeline", "cg.toml"), "rb") as f:
        pipe = tomllib.load(f)

    def get(d, path):
        for k in path:
            if not isinstance(d, dict) or k not in d:
                return None
            d = d[k]
        return d
    builtin = {k: get(opts, path) for k, path in CG_KEYS.items()}  # the options are nested as in the TOML
    piped = {k: get(pipe, path) for k, path in CG_KEYS.items()}
    piped = {k: (builtin[k] if v is None else v) for k, v in piped.items()}  # a key cg.toml leaves out: the built-in
    return builtin, piped


def same(a, b):
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return abs(a - b) <= 1e-12 * max(abs(a), abs(b), 1e-300)
    return str(a) == str(b)


def run(ctx):
    sim = simulator_defaults(ctx)
    cg_builtin, cg_pipeline = cg_defaults(ctx)
    rows, mismatches, questioned, count = [], [], [], 0
    for name in ctx.order:
        if name == "defaults":
            continue
        if name in ctx.decisions:
            entries, measured = ctx.decisions[name], "this run"
        elif name in ctx.kept_decisions:
            entries, measured = ctx.kept_decisions[name]["decisions"], ctx.kept_decisions[name]["measured"]
        else:
            continue
        for d in entries:
            count += 1
            setting, value = d["setting"], d["value"]
            if setting in sim:
                real = [("tumbler-sim", sim[setting])]
            elif setting in CG_KEYS:
                real = [("tumbler-cg", cg_builtin[setting]), ("pipeline/cg.toml", cg_pipeline[setting])]
            else:
                raise BenchError(f"section {name} decided on '{setting}', which this section cannot look up; add it "
                                 "to simulator_defaults or CG_KEYS in bench/suite/defaults.py")
            for tool, v in real:
                if not same(v, value):
                    mismatches.append(f"{name}: {setting} measured against {value!r}, but {tool}'s default is {v!r}")
            if not d["supported"]:
                questioned.append(f"`{setting}` ({name})")
            rows.append([f"`{setting}`", d["default"], f"{name}" + ("" if measured == "this run" else f" ({measured})"),
                         "yes" if d["supported"] else "**no: see the section**", d["finding"]])
    if mismatches:
        raise BenchError("a section measured against a default the tools do not have (update its DEFAULT constant "
                         "or the tool):\n  " + "\n  ".join(mismatches))
    if not rows:
        raise BenchError("no section recorded a decision: run the other sections first")
    md = ["Every default a section measures, what it measured, and whether its figures support keeping it (the rule "
          "of each is in its section's last paragraph). The defaults were checked against the tools: "
          f"`tumbler-sim --print-scene` (Δt = t_c/{sim['time.dt']}, output every {sim['output.interval']:g}), "
          "tumbler-cg's resolved options of a run given none, and pipeline/cg.toml.\n",
          md_table(["setting", "default", "measured in", "supported by the data", "what decides it"], rows)]
    if questioned:
        md.append(f"\n**{len(questioned)} of {count} verdicts question a default**: " + ", ".join(questioned)
                  + ". Each section says what the data suggest instead.")
    else:
        md.append(f"\n**All {count} verdicts support the defaults the tools have.**")
    return Section(markdown="\n".join(md) + "\n")
