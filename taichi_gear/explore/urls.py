"""The page's address holds its view: the inspected point by its coordinates in the file
(``?omega=1.37391&F=0.0623529`` on an ω × F map, ``?omega=…`` on an ω sweep) and the
zoom (``view=x0,x1,y0,y1``, or ``view=x0,x1`` on a sweep). The page writes them as they
change (URL_JS, in the browser), and a page opened at such an address shows that view.
A value that is not a number, or a point outside the file, is refused on the page as a
click would be; so is a zoom that shows none of the file (one that shows more is cut to
the file's range), and a value of a parameter the file holds fixed that is not the
file's (``F=0.2`` on an ω sweep at F = 0.1)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taichi_gear.conventions import AXIS_PARAMETERS

from .session import RequestError, Source, cell_range

#: A parameter the file holds fixed, named in an address, must be the file's value to
#: this relative tolerance (as the page writes it, with repr's digits).
SAME_VALUE = 1e-9
#: How far beyond the file's range a zoom may reach (a share of the range), as the page's
#: own margins do; a zoom reaching farther is cut there.
MARGIN = 0.05

#: Rewrites the address from the inspected point (a ColumnDataSource of names and exact
#: values) and the ranges, at most every 0.2 s (browsers throttle history changes).
URL_JS = """
clearTimeout(window.taichiGearAddress);
window.taichiGearAddress = setTimeout(() => {
  const params = new URLSearchParams(window.location.search);
  const d = point.data;
  for (let i = 0; i < d.name.length; i++) { params.set(d.name[i], d.value[i]); }
  const view = [x_range.start, x_range.end];
  if (y_range) { view.push(y_range.start, y_range.end); }
  params.set("view", view.map(v => Number(v).toPrecision(8)).join(","));
  window.history.replaceState(null, "", window.location.pathname + "?" + params.toString());
}, 200);
"""


@dataclass(frozen=True)
class View:
    """What an address asks for: a point (x, y) in the file's coordinates (y None on a
    sweep) and a zoom (x0, x1[, y0, y1]); None where it asks for none."""

    point: tuple | None
    zoom: tuple | None


def _number(name: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise RequestError(f"the address's {name} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise RequestError(f"the address's {name} must be finite, got {text!r}")
    return value


def view_of_url(source: Source, arguments: dict) -> View:
    """The View of a request's query ``arguments`` (Tornado's: name → list of bytes)."""
    args = {k: v[-1].decode("utf-8", "replace") for k, v in arguments.items() if v}
    r = source.result
    names = [r.x.name, r.y.name] if source.kind == "map" else [r.param]
    given = [n for n in names if n in args]
    point = None
    if given:
        if len(given) != len(names):
            missing = next(n for n in names if n not in args)
            raise RequestError(f"the address gives {given[0]} but not {missing}: a point "
                               f"needs both")
        values = [_number(n, args[n]) for n in names]
        point = (values[0], values[1] if len(values) > 1 else None)
    zoom = None
    if "view" in args:
        parts = args["view"].split(",")
        if len(parts) != 2 * len(names):
            raise RequestError(f"the address's view must be {2 * len(names)} numbers "
                               f"separated by commas, got {args['view']!r}")
        zoom = tuple(_number("view", p) for p in parts)
        if any(lo >= hi for lo, hi in zip(zoom[::2], zoom[1::2])):
            raise RequestError(f"the address's view must go from low to high, got "
                               f"{args['view']!r}")
        zoom = _within_file(source, names, zoom)
    _fixed_as_in_file(source, names, args)
    return View(point, zoom)


def _extent(source: Source, name: str) -> tuple:
    """(low, high) of the file along ``name``: its cells' outer edges, a map's or a
    sweep's points' (a window round a one-point sweep's value)."""
    r = source.result
    if source.kind == "map":
        return cell_range(r.x.values if name == r.x.name else r.y.values)
    return cell_range(np.sort(r.values))


def _within_file(source: Source, names: list, zoom: tuple) -> tuple:
    """The zoom cut to the file's range (and MARGIN); one that shows none of the file is
    refused."""
    out = []
    for name, lo, hi in zip(names, zoom[::2], zoom[1::2]):
        low, high = _extent(source, name)
        if hi <= low or lo >= high:
            raise RequestError(f"the address's view of {name} [{lo:.6g}, {hi:.6g}] shows "
                               f"none of the file's [{low:.6g}, {high:.6g}]")
        margin = MARGIN * (high - low)
        out += [max(lo, low - margin), min(hi, high + margin)]
    return tuple(out)


def _fixed_as_in_file(source: Source, names: list, args: dict) -> None:
    """A parameter the address names that the file holds fixed must have its value."""
    for name in AXIS_PARAMETERS:
        if name in names or name not in args:
            continue
        value, held = _number(name, args[name]), float(getattr(source.result.params, name))
        if abs(value - held) > SAME_VALUE * max(abs(held), 1.0):
            raise RequestError(f"the address gives {name} = {value:.6g}, but this file "
                               f"holds {name} = {held:.6g} fixed")
