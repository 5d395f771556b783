#!/usr/bin/python3
"""Integration check of the benchmark suite: `run.py --quick --only <section>` for each section,
into a temporary folder, must write a benchmarks.md whose tables parse, whose numbers are all
finite, whose reference rows have zero error and other rows a non-zero one, and the figures it
links. Registered with ctest (label integration); uses BUILD/bench-cache/suite-quick.

    test_quick_run.py BUILD
"""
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

    def test_precision(self):
        text, found = self.run_section("precision")
        check = [(h, r) for h, r in found if "largest difference / float spacing" in h]
        self.assertEqual(len(check), 1)
        for r in check[0][1]:
            self.assertLessEqual(float(r[-1]), 0.5, r)
        fields = [(h, r) for h, r in found if h == ["field", "max", "rms"]][0][1]
        for r in fields:  # float rounding (~1e-7 relative) must show, but stay far below 1 %
            self.assertLess(float(r[2]), 1e-2, r)
        sizes = [(h, r) for h, r in found if "size (MB)" in h][0][1]
        self.assertLess(float(sizes[1][1]), float(sizes[0][1]))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print("usage: test_quick_run.py BUILD", file=sys.stderr)
        sys.exit(2)
    BUILD = os.path.abspath(sys.argv.pop(1))
    unittest.main(verbosity=1)
