"""How the messages and summaries write counts and numbers."""

from __future__ import annotations


def plural(count: int, noun: str, many: str | None = None) -> str:
    """``1 attractor``, ``2 attractors`` (``many``: the plural where it is not noun + s)."""
    return f"{count:,} {noun if count == 1 else many or noun + 's'}"


def big_number(value: float) -> str:
    """A count as digits with separators up to a trillion, beyond that as 1.26e+301."""
    return f"{value:,.0f}" if abs(value) < 1e12 else f"{value:.3g}"


def tle_text(tle: float) -> str:
    """A top Lyapunov exponent to six decimals, or in exponent form where that would read
    as a signed zero (``-0.000000`` says nothing of a TLE of -3e-08)."""
    return f"{tle:+.2e}" if 0 < abs(tle) < 5e-7 else f"{tle:+.6f}"


def fraction_text(fraction: float, error: float, cells: int) -> str:
    """A basin fraction ± its error for a legend; a basin of a few cells by their count
    ("2 cells, <0.1%"), not a fraction that reads as none ("0.0% ± 0.0%")."""
    if fraction < 0.0005:
        return f"{int(cells)} cell{'s' if cells != 1 else ''}, <0.1%"
    return f"{100 * fraction:.1f}% ± {100 * error:.1f}%"
