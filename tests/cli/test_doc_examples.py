"""The outputs that docs/USAGE.md prints for its examples are what the commands print now:
each example runs, and its line is compared with the doc's (times left out, and residuals
at rounding level, which the CPU's instruction set may change). The long examples (a
400-point sweep, the README's 160 × 120 map and its curves) run with --runslow.

These tests keep the docs in step with the code; they are no check of the numbers, which
come from the code itself. The trajectory's code and TLE are checked against the
reference integrator in test_lyapunov and tests/data/code_reference.json, the orbit's
multipliers in test_orbits."""

import re
from pathlib import Path

import pytest

from cli.main import main

USAGE = Path(__file__).resolve().parents[2] / "docs" / "USAGE.md"


def documented(start: str) -> str:
    """The text that USAGE.md says is printed, in ``prints `…` `` (or ```` `…` ```` after
    "The second prints"), that begins with ``start``."""
    text = USAGE.read_text()
    found = re.findall(r"prints `([^`]*)`", text)
    matches = [f for f in found if f.startswith(start)]
    assert len(matches) == 1, (start, matches)
    return matches[0]


def normal(line: str) -> str:
    """Whitespace collapsed (the doc wraps its lines), times and the output path left
    out, residuals below 1e-9 read as such."""
    line = " ".join(line.split())
    line = re.sub(r"in \d+(\.\d+)? s", "in … s", line)
    line = re.sub(r"= \d(\.\d+)?e-(1\d|9)\)", "= tiny)", line)
    line = re.sub(r"wrote (them into|…) \S+", "wrote them into …", line)
    return re.sub(r"wrote \S+", "wrote …", line)


def printed(args, capsys, tmp_path, line: int = 0) -> str:
    capsys.readouterr()
    assert main(args) == 0
    return capsys.readouterr().out.strip().splitlines()[line]


@pytest.mark.parametrize("args, start", [
    (["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25"], "1-1-1-1-1  TLE"),
    (["orbit", "--omega", "1.745", "--F", "0.13", "--eps", "0.25", "--n", "3",
      "--transient", "300"], "3-1-1-1-1  saddle"),
    (["map", "--x", "omega:1.8:2.4:64", "--y", "eps:0.1:0.3:32", "--F", "0.1", "--ics", "4"],
     "omega × eps map of 64×32"),
], ids=["trajectory", "orbit", "map-ics"])
def test_an_example_prints_what_the_docs_say(args, start, capsys, tmp_path):
    if args[0] == "map":
        args = [*args, "--out", str(tmp_path / "m.h5")]
    assert normal(printed(args, capsys, tmp_path)) == normal(documented(start))


def test_a_trajectorys_engineering_line_is_what_the_docs_say(capsys, tmp_path):
    args = ["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25"]
    assert normal(printed(args, capsys, tmp_path, line=1)) == normal(
        documented("dynamic factor 11.4882"))


@pytest.mark.slow
def test_the_sweep_example_prints_what_the_docs_say(capsys, tmp_path):
    args = ["sweep", "--param", "F", "--start", "0.2", "--stop", "0.02", "--num", "400",
            "--omega", "1.5", "--eps", "0.25", "--out", str(tmp_path / "s.h5")]
    assert normal(printed(args, capsys, tmp_path)) == normal(documented("F sweep of 400"))


@pytest.mark.slow
def test_the_readmes_map_and_the_curves_example_print_what_the_docs_say(capsys, tmp_path):
    out = tmp_path / "m.h5"
    line = printed(["map", "--x", "omega:0.2:2.0:160", "--y", "F:0.02:0.2:120", "--eps",
                    "0.25", "--out", str(out)], capsys, tmp_path)
    readme = (USAGE.parents[1] / "README.md").read_text().splitlines()
    assert normal(line) == normal(next(r for r in readme
                                       if r.startswith("omega × F map of 160×120")))
    line = printed(["curves", str(out)], capsys, tmp_path)
    assert normal(line) == normal(documented("229 curves"))
