#!/usr/bin/python3
"""Integration check of the benchmark suite: `run.py --quick --only <section>` for each section,
into a temporary folder, must write a benchmarks.md whose tables parse, whose numbers are all
finite, whose reference rows have zero error and other rows a non-zero one, and the figures it
links; for the simulator sections, that collision and sphere-gas errors fall when Δt falls (t_c/100
against t_c/10), that list builds never grow with the skin while the contacts stay the same, and
that the drums hold 2000 (R/15)² particles. Registered with ctest (label integration); uses
BUILD/bench-cache/suite-quick.

    test_quick_run.py BUILD
"""
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
BUILD = None
NUMBER = re.compile(r"^[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?$")


def tables(text):
    """Every markdown table as (header cells, [row cells])."""
    out, current = [], None
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if current is None:
                current = (cells, [])
            elif not all(set(c) <= set("-:") for c in cells):
                current[1].append(cells)
        elif current is not None:
            out.append(current)
            current = None
    if current is not None:
        out.append(current)
    return out


def numbers(cells):
    vals = []
    for c in cells:
        head = c.split(" ")[0]
        if head.lower() in ("nan", "inf", "-inf"):
            vals.append(float("nan"))
        elif NUMBER.match(head):
            vals.append(float(head))
    return vals


class QuickRun(unittest.TestCase):
    def run_section(self, name):
        out = tempfile.mkdtemp(prefix=f"bench-{name}-")
        p = subprocess.run([sys.executable, os.path.join(HERE, "run.py"), "--build", BUILD, "--out", out,
                            "--quick", "--only", name], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr[-3000:])
        with open(os.path.join(out, "benchmarks.md")) as f:
            text = f.read()
        self.assertIn(f"<!-- section {name} begin -->", text)
        for fig in re.findall(r"\]\((benchmarks/[^)]+\.png)\)", text):
            self.assertTrue(os.path.getsize(os.path.join(out, fig)) > 1000, fig)
        found = tables(text)
        self.assertTrue(found, "no table in the section")
        for header, rows in found:
            for row in rows:
                self.assertEqual(len(row), len(header), f"ragged row {row} under {header}")
                for v in numbers(row[1:]):
                    self.assertTrue(math.isfinite(v), f"non-finite number in {row}")
        return text, found

    def test_cg_settings(self):
        _, found = self.run_section("cg_settings")
        error_tables = [(h, r) for h, r in found if "S (abs)" in h]
        self.assertEqual(len(error_tables), 3)  # stride, grid, kernel
        for header, rows in error_tables:
            first_error = header.index("time (s)") + 1
            refs = [r for r in rows if "(ref)" in r[0]]
            self.assertEqual(len(refs), 1, rows)
            self.assertTrue(all(float(c) == 0 for c in refs[0][first_error:]), refs[0])
            for r in rows:
                if r is not refs[0]:
                    self.assertGreater(max(numbers(r[first_error:])), 0, r)

    def test_storage(self):
        text, found = self.run_section("storage")
        sizes = {r[0]: r for h, r in [(h, r) for h, rows in found if "size (GB)" in h for r in rows]}
        ref = sizes["double, 0.01 (reference)"]
        # fewer frames and fewer bytes per value: smaller files, in the order of the variants
        self.assertLess(float(sizes["double, 0.05"][1]), float(sizes["double, 0.02"][1]))
        self.assertLess(float(sizes["double, 0.02"][1]), float(ref[1]))
        self.assertLess(float(sizes["single, 0.03"][2]), float(sizes["double, 0.03"][2]))  # kB per particle frame
        self.assertLess(float(sizes["fixed 3, 0.03"][2]), float(sizes["single, 0.03"][2]))
        self.assertLess(float(sizes["fixed 2, 0.03"][3]), float(sizes["fixed 4, 0.03"][3]))  # kB per contact frame
        errors = [(h, rows) for h, rows in found if "worst rise" in h][0]
        by_label = {r[0]: r for r in errors[1]}
        self.assertTrue(all(float(c) == 0 for c in by_label["double, 0.01 (reference)"][1:6]))
        for label, r in by_label.items():
            if label != "double, 0.01 (reference)":  # every variant changes the fields a little
                self.assertGreater(max(numbers(r[1:5])), 0, r)
        self.assertIn("**Defaults.**", text)

    # --- the simulator sections -------------------------------------------------------------
    def test_sim_timestep(self):
        text, found = self.run_section("sim_timestep")
        collisions = [(h, r) for h, r in found if h[0] == "Δt" and "sphere–sphere" in h]
        self.assertEqual(len(collisions), 1)  # quick: e = 0.1 only
        header, rows = collisions[0]
        by_dt = {r[0]: r for r in rows}
        self.assertIn("t_c/10", by_dt)
        self.assertIn("t_c/100", by_dt)
        for col in range(1, len(header)):  # each cell: error in t_c / error in e
            coarse = [float(x) for x in by_dt["t_c/10"][col].split("/")]
            fine = [float(x) for x in by_dt["t_c/100"][col].split("/")]
            for c, f in zip(coarse, fine):  # a second-order integrator: errors fall with dt
                self.assertGreater(c, 0, header[col])
                self.assertLess(f, c / 10, header[col])
        gases = [(h, r) for h, r in found if "gas: 90 spheres" in h][0]
        g = {r[0]: r for r in gases[1]}
        self.assertLess(float(g["t_c/100"][1]), float(g["t_c/10"][1]))  # sphere gas: O(dt²) drift
        for r in gases[1]:
            self.assertEqual(r[4], "0", r)  # no unconverged spheroid kernel solve
        cost = [(h, r) for h, r in found if "cost (ms per t_c)" in h][0][1]
        default = [r for r in cost if "(default)" in r[0]]
        self.assertEqual(len(default), 1)
        self.assertGreater(float(default[0][5]), 0)
        self.assertIn("Which default this supports", text)

    def test_sim_skin(self):
        text, found = self.run_section("sim_skin")
        rows = [(h, r) for h, r in found if "skin (d)" in h][0][1]
        for ar in ("1", "2.5"):
            every = [r for r in rows if r[0] == ar]
            contacts = [float(r[6]) for r in every]  # the list holds every touching pair whatever the setting
            self.assertLess(max(contacts) - min(contacts), 1e-3 * max(contacts), ar)
            self.assertTrue(all(float(r[3]) > 0 for r in every))
            builds_of = {}
            for policy in ("half_skin", "two_largest"):
                mine = [r for r in every if r[2].split(" ")[0] == policy]
                self.assertGreaterEqual(len(mine), 3, ar)
                skins = [float(r[1]) for r in mine]
                self.assertEqual(skins, sorted(skins))
                builds = [float(r[5]) for r in mine]
                # a larger skin is rebuilt later along the same trajectory: never more builds
                self.assertEqual(builds, sorted(builds, reverse=True), ar)
                self.assertGreater(builds[0], builds[-1], ar)
                builds_of[policy] = builds
            # two_largest rebuilds when half_skin would at the latest
            for a, b in zip(builds_of["two_largest"], builds_of["half_skin"]):
                self.assertLessEqual(a, b, ar)
        self.assertIn("Which default this supports", text)

    def test_sim_solver(self):
        text, found = self.run_section("sim_solver")
        header, rows = [(h, r) for h, r in found if "tolerance" in h and "start" in h][0]
        col = {name: header.index(name) for name in ("AR", "start", "tolerance", "cap", "mean iterations",
                                                     "fallbacks / failures", "overlap error")}
        cell = {(r[col["AR"]], r[col["start"]], float(r[col["tolerance"]]), int(r[col["cap"]])): r for r in rows}
        for ar in ("0.5", "2.5"):
            for start in ("warm", "cold"):
                loose, tight = cell[(ar, start, 1e-3, 40)], cell[(ar, start, 1e-8, 40)]
                # a looser tolerance stops Newton earlier and leaves a larger (still small) error
                self.assertLess(float(loose[col["mean iterations"]]), float(tight[col["mean iterations"]]))
                self.assertGreater(float(loose[col["overlap error"]]), float(tight[col["overlap error"]]))
                self.assertLess(float(loose[col["overlap error"]]), 1e-3)
                for r in (loose, tight):
                    self.assertTrue(r[col["fallbacks / failures"]].endswith("/ 0"), r)  # never a failure
            # a cap of 3 sends cold starts to the fallback
            fb = int(cell[(ar, "cold", 1e-8, 3)][col["fallbacks / failures"]].split("/")[0])
            self.assertGreater(fb, 0, ar)
        drum = [(h, r) for h, r in found if "spheroid pairs: mean iterations" in h][0][1]
        self.assertEqual(len(drum), 2)
        iters = {float(r[0].split(" ")[0]): float(r[3]) for r in drum}
        self.assertLess(iters[1e-4], iters[1e-8])  # the drum's solves stop earlier too
        self.assertIn("Which defaults this supports", text)

    def test_sim_flow(self):
        text, found = self.run_section("sim_flow")
        header, rows = [(h, r) for h, r in found if "surface angle (°)" in h][0]
        by_dt = {r[1].split(" ")[0]: r for r in rows}
        self.assertIn("t_c/200", by_dt)
        self.assertIn("(reference)", by_dt["t_c/200"][1])
        self.assertIn("noise: angle", by_dt["t_c/200"][-1])
        cost = {k: float(r[2]) for k, r in by_dt.items()}
        self.assertGreater(cost["t_c/200"], cost["t_c/20"])  # more steps per time unit cost more
        for k, r in by_dt.items():
            angle = float(r[3])
            self.assertTrue(0 <= angle < 90, r)
            if k != "t_c/200":  # another Δt gives another trajectory: a non-zero, small difference
                self.assertGreater(float(r[5]), 0, r)
                self.assertLess(float(r[5]), 1.0, r)
        self.assertIn("What this says about the default", text)

    def test_sim_scaling(self):
        text, found = self.run_section("sim_scaling")
        rows = [(h, r) for h, r in found if "µs/step per bulk particle" in h][0][1]
        self.assertGreaterEqual(len(rows), 2)
        for r in rows:
            R, n = float(r[0]), int(r[1])
            self.assertEqual(n, round(2000 * (R / 15) ** 2), r)  # the paper drum's fill, ∝ R²
            self.assertAlmostEqual(float(r[5]), 1e3 * float(r[4]) / n, delta=0.02 * float(r[5]))
            self.assertIn("settled at t =", r[-1])

    # --- the defaults, gathered ---------------------------------------------------------------
    def test_defaults(self):
        out = tempfile.mkdtemp(prefix="bench-defaults-")
        cmd = [sys.executable, os.path.join(HERE, "run.py"), "--build", BUILD, "--out", out, "--quick"]
        p = subprocess.run(cmd + ["--only", "storage", "--only", "sim_skin", "--only", "defaults"],
                           capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr[-3000:])
        with open(os.path.join(out, "benchmarks.md")) as f:
            text = f.read()
        section = text[text.index("<!-- section defaults begin -->"):]
        rows = [r for h, r in tables(section) if "supported by the data" in h][0]
        self.assertEqual(sorted(r[0] for r in rows),
                         ["`output.interval`", "`output.precision`", "`time.rebuild`", "`time.skin`"])
        self.assertEqual(sorted(r[2] for r in rows), ["sim_skin", "sim_skin", "storage", "storage"])  # measured now
        # A section that measured against a default the tools do not have stops the run (exit 2): the
        # kept sim_skin verdict is edited to claim the skin was 0.3.
        path = os.path.join(out, "benchmarks", "decisions.json")
        with open(path) as f:
            kept = json.load(f)
        kept["sim_skin"]["decisions"][0]["value"] = 0.3
        with open(path, "w") as f:
            json.dump(kept, f)
        p = subprocess.run(cmd + ["--only", "defaults"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2, p.stderr[-3000:])
        self.assertIn("time.skin measured against 0.3, but tumbler-sim's default is 0.1", p.stderr)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print("usage: test_quick_run.py BUILD", file=sys.stderr)
        sys.exit(2)
    BUILD = os.path.abspath(sys.argv.pop(1))
    unittest.main(verbosity=1)
