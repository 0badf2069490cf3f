"""The reference integrator's codes at the points whose codes the tests assert
(tests/data/code_reference.json, written by tests/make_code_reference.py, which says how
each code is read from the reference's own records)."""

import json
from functools import cache
from pathlib import Path

PATH = Path(__file__).parent / "data" / "code_reference.json"


@cache
def _points() -> dict:
    return json.loads(PATH.read_text())["points"]


def reference_code(name: str) -> str:
    """The reference's code of the point ``name`` (a key of make_code_reference.POINTS)."""
    points = _points()
    if name not in points:
        raise KeyError(f"{name!r} is not in {PATH.name}: add it to make_code_reference.POINTS "
                       "and run python tests/make_code_reference.py")
    return points[name]["code"]


def reference_period(name: str) -> int:
    """The period n of the reference's code at ``name`` (0 where it is aperiodic)."""
    code = reference_code(name)
    return 0 if code == "aperiodic" else int(code.split("-")[0])


def point_name(omega, F, model: str = "five-state") -> str:
    """The name of the point (ω, F, ε = 0.25) in the reference table."""
    name = f"omega {omega}, F {F}"
    return name if model == "five-state" else f"{model} {name}"


def bistable_codes() -> set:
    """The codes the reference reaches from a 16×16 grid of starts at the bistable point
    (ω, F, ε) = (2.0, 0.1, 0.2) (tests/data/basin_reference.json, written by
    tests/make_basin_reference.py): its two attractors. One start on a basin boundary is
    still aperiodic after 600 periods there; it is no attractor."""
    cells = json.loads((PATH.parent / "basin_reference.json").read_text())["cells"]
    codes = [c["code"] for c in cells]
    assert codes.count("aperiodic") <= 1
    return set(codes) - {"aperiodic"}
