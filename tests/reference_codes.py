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
