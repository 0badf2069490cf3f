"""The page's address holds its view: the inspected point by its coordinates in the file
(``?omega=1.37391&F=0.0623529`` on an ω × F map, ``?omega=…`` on an ω sweep) and the
zoom (``view=x0,x1,y0,y1``, or ``view=x0,x1`` on a sweep). The page writes them as they
change (URL_JS, in the browser), and a page opened at such an address shows that view.
A value that is not a number, or a point outside the file, is refused on the page as a
click would be."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .session import RequestError, Source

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
    return View(point, zoom)
