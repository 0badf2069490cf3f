"""Axes of sweeps and maps, each sampled on a linear grid: ω, F or ε, and for maps the
initial state's x0 or v0 too."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taichi_gear.conventions import AXIS_PARAMETERS, MAP_AXES
from taichi_gear.params import ParameterError

#: Values of the parameters that are not axes, unless given.
DEFAULT_FIXED = {"omega": 1.0, "F": 0.1, "eps": 0.25}
#: Points along one axis, at most (a 10⁵ × 10⁵ map is already 10¹⁰ points).
MAX_AXIS_POINTS = 100_000


@dataclass(frozen=True)
class Axis:
    """``num`` values of ``name`` (a parameter, or a coordinate of the initial state)
    from ``start`` to ``stop`` (inclusive)."""

    name: str
    start: float
    stop: float
    num: int

    def __post_init__(self) -> None:
        if self.name not in MAP_AXES:
            raise ParameterError(
                f"axis parameter must be one of {', '.join(MAP_AXES)}, got {self.name!r}"
            )
        for label, value in (("start", self.start), ("stop", self.stop)):
            if not math.isfinite(value):
                raise ParameterError(f"{self.name} axis {label} must be finite, got {value!r}")
        if not isinstance(self.num, int) or self.num < 1:
            raise ParameterError(f"{self.name} axis needs at least 1 point, got {self.num!r}")
        if self.num > MAX_AXIS_POINTS:
            raise ParameterError(f"{self.name} axis has {self.num!r} points, more than "
                                 f"{MAX_AXIS_POINTS}")
        if self.num > 1 and self.start == self.stop:
            raise ParameterError(
                f"{self.name} axis start and stop are equal ({self.start!r}) with {self.num} points"
            )
        if self.name == "omega" and min(self.start, self.stop) <= 0:
            raise ParameterError(
                f"omega axis must stay > 0, got {self.start!r} to {self.stop!r}"
            )

    @property
    def values(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.num)

    def spec(self) -> str:
        return f"{self.name}:{self.start!r}:{self.stop!r}:{self.num}"


def parse_axis(text: str) -> Axis:
    """``name:start:stop:num`` → Axis, e.g. ``omega:0.2:2.0:512``."""
    parts = text.split(":")
    if len(parts) != 4:
        raise ParameterError(f"axis must read name:start:stop:num, got {text!r}")
    name, start, stop, num = parts
    try:
        start_f, stop_f = float(start), float(stop)
    except ValueError:
        raise ParameterError(f"axis {text!r}: start and stop must be numbers") from None
    try:
        num_i = int(num)
    except ValueError:
        raise ParameterError(f"axis {text!r}: num must be an integer, got {num!r}") from None
    return Axis(name, start_f, stop_f, num_i)


def fixed_values(axes: tuple[Axis, ...], given: dict) -> dict:
    """Values of the parameters that are not axes; an axis given a fixed value is an error."""
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise ParameterError(f"the same parameter appears on two axes: {names[0]!r}")
    fixed = {}
    for name in AXIS_PARAMETERS:
        value = given.get(name)
        if name in names:
            if value is not None:
                raise ParameterError(f"{name} is an axis; it cannot also be fixed to {value!r}")
            continue
        fixed[name] = DEFAULT_FIXED[name] if value is None else value
    return fixed


def parameter_axes(axes: tuple[Axis, ...]) -> tuple[Axis, ...]:
    """The axes that run along a parameter (ω, F, ε), not the initial state."""
    return tuple(a for a in axes if a.name in AXIS_PARAMETERS)
