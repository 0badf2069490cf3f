"""Figures in the style of the paper's: phase portraits with Poincaré points and the contact
lines, meshing-force histories. Every function takes a results object and returns the
matplotlib figure (written to ``path`` when given); nothing here computes dynamics."""

from __future__ import annotations

import functools

import numpy as np

from taichi_gear.conventions import N_STATES

#: One colour per meshing state (MODEL.md §3, conventions.STATE_NAMES' order).
STATE_COLOURS = ("#1b5e20", "#66bb6a", "#9e9e9e", "#ef9a9a", "#b71c1c")


def _saved(fig, path, dpi: int):
    """Write ``fig`` to ``path`` (if given) and release it from pyplot, which would
    otherwise keep every figure of a long session; the figure is returned either way."""
    if path is not None:
        fig.savefig(path, dpi=dpi)
        _pyplot().close(fig)
    return fig


def _pyplot():
    import matplotlib.pyplot as plt  # matplotlib falls back to Agg without a display

    return plt


def _state_line(ax, x, y, state):
    """A line coloured segment by segment by the meshing state at its start."""
    from matplotlib.collections import LineCollection

    pts = np.column_stack([x, y])
    ok = np.isfinite(pts).all(axis=1)
    pts, state = pts[ok], state[ok]
    if len(pts) < 2:
        return
    segments = np.stack([pts[:-1], pts[1:]], axis=1)
    colours = [STATE_COLOURS[int(s)] if 0 <= s < N_STATES else "k" for s in state[:-1]]
    ax.add_collection(LineCollection(segments, colors=colours, linewidths=1.0))
    ax.autoscale()


def _panel_letter(ax, letter: str) -> None:
    """The panel's letter at its top left, on white: it reads over a line that runs there
    (a TLE panel's zero line, when every TLE is negative)."""
    ax.text(0.01, 0.98, f"({letter})", transform=ax.transAxes, fontsize=10,
            fontweight="bold", va="top", ha="left", zorder=6,
            bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1})


def _contact_lines(ax, p, lo: float, hi: float, moving=None) -> list[str]:
    """The lines x = ±Ds, ±Dd on an x axis from lo to hi, labelled on a top axis; with
    ``moving`` (the range of D(φ) of the paper preset) a band shows how far D moves.
    Returns the labels of the lines outside the axis."""
    levels = {"$-D_s$": -p.Ds, "$-D_d$": -p.Dd, "$+D_d$": p.Dd, "$+D_s$": p.Ds}
    inside = {k: v for k, v in levels.items() if lo <= v <= hi}
    for name, level in inside.items():
        ax.axvline(level, ls="--" if "s" in name else ":", lw=0.9, c="0.3")
    if moving is not None:
        for sign in (1, -1):
            ax.axvspan(sign * moving[0], sign * moving[1], color="0.85", lw=0, zorder=0)
    top = ax.secondary_xaxis("top")
    top.set_xticks(list(inside.values()), list(inside.keys()), fontsize=8, rotation=90)
    return [f"{k} = {v:+.3g}" for k, v in levels.items() if k not in inside]


def _uniform(t, x, n):
    """x(t) on n equally spaced times over t's range (the steps of a mesh period are not
    equally long: the zones have their own step lengths)."""
    grid = np.linspace(t[0], t[-1], n)
    return grid, np.interp(grid, t, x)


def periodic_windows(values, codes, kinds, most: int = 10):
    """(start, stop, code) of the ``most`` widest runs of one periodic code (two points at
    least), in sweep order: the windows the diagram labels, however narrow."""
    runs = []
    n = len(codes)
    i = 0
    while i < n:
        j = i
        while j + 1 < n and codes[j + 1] == codes[i]:
            j += 1
        if kinds[i] == 0 and j > i:
            runs.append((abs(values[j] - values[i]), i, values[i], values[j], str(codes[i])))
        i = j + 1
    widest = sorted(runs, key=lambda r: (-r[0], r[1]))[:most]
    return [(lo, hi, code) for _, _, lo, hi, code in sorted(widest, key=lambda r: r[1])]


#: The paper's colours for the two lines of a panel: magenta for +D, green for −D.
SECTION_COLOURS = ("#c2185b", "#2e7d32")


def _robust_scale(ax, data) -> None:
    """A y axis on which one far-reaching branch does not flatten the rest: where the
    largest |value| exceeds five times the typical one (the 75th percentile of |value|),
    the axis is linear up to twice that and logarithmic beyond (matplotlib's symlog),
    and says so."""
    finite = np.abs(np.asarray(data)[np.isfinite(data)])
    if finite.size < 20:
        return
    typical = float(np.percentile(finite, 75))
    if typical > 0 and finite.max() > 5 * typical:
        ax.set_yscale("symlog", linthresh=2 * typical, linscale=2.0)
        ax.text(0.01, 0.02, f"linear within ±{2 * typical:.2g}, logarithmic beyond",
                transform=ax.transAxes, ha="left", va="bottom", fontsize=7, color="0.3")


#: Colour of the continued branches in a sweep's panel (a).
BRANCH_COLOUR = "C0"


def branch_segments(branches: dict) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    """(values, x, stable) of each run of branch points of one branch and one stability,
    for each of its strobe points: the lines a diagram draws (a run includes the first
    point of the next, so that the line is unbroken where stability changes)."""
    out = []
    ids, stable = branches["branch"], branches["stable"].astype(bool)
    for b in np.unique(ids):
        rows = np.nonzero(ids == b)[0]
        cuts = np.nonzero(np.diff(stable[rows]))[0] + 1
        for part in np.split(np.arange(rows.size), cuts):
            take = rows[part[0]:min(part[-1] + 2, rows.size)] if part.size else rows[:0]
            if take.size < 2:
                continue
            for j in range(int(branches["n"][rows[0]])):
                out.append((branches["value"][take], branches["strobe_x"][take, j],
                            bool(stable[take[0]])))
    return out


def _draw_branches(ax, branches: dict | None) -> list:
    """Continued branches as AUTO draws them: stable solid, unstable dashed. Returns the
    legend's handles (the figure puts them below its panels, off the data)."""
    if branches is None or branches["value"].size == 0:
        return []
    unstable = {"lw": 0.9, "ls": (0, (4, 2)), "alpha": 0.7}
    for values, x, stable in branch_segments(branches):
        ax.plot(values, x, c=BRANCH_COLOUR, zorder=1,
                **({"lw": 2.0, "ls": "-"} if stable else unstable))
    plt = _pyplot()
    return [plt.Line2D([], [], c=BRANCH_COLOUR, lw=2.0, label="stable orbit"),
            plt.Line2D([], [], c=BRANCH_COLOUR, label="unstable orbit", **unstable),
            plt.Line2D([], [], ls="none", marker="o", ms=2.5, c="k", label="simulated"),
            plt.Line2D([], [], ls="none", marker="o", ms=6, mfc="k", mec="w",
                       label="bifurcation (stable orbit or attractor)")]


#: Shades of successive periodic windows: two neighbours never merge into one band.
WINDOW_SHADES = ("0.93", "0.86")
#: Room a window's label takes across panel (a), in points (7-point text and its pad).
WINDOW_LABEL_POINTS = 10.0


def _label_windows(ax, windows: list) -> None:
    """Shade each periodic window (alternating shades), and label as many as fit, widest
    first, so that no two labels overlap."""
    fig = ax.figure
    lo, hi = ax.get_xlim()
    room = WINDOW_LABEL_POINTS / (fig.get_figwidth() * 72.0 * ax.get_position().width)
    for i, (start, stop, code) in enumerate(windows):
        ax.axvspan(start, stop, color=WINDOW_SHADES[i % 2], lw=0, zorder=0)
    for start, stop, code in windows_to_label(windows, room * abs(hi - lo)):
        ax.annotate(code, ((start + stop) / 2, 0.98), xycoords=("data", "axes fraction"),
                    ha="center", va="top", fontsize=7, rotation=90,
                    bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1})


def windows_to_label(windows: list, room: float) -> list:
    """The windows (start, stop, code) that get a label: widest first, each whose centre
    lies at least ``room`` (the parameter's units) from every label placed before it."""
    placed, chosen = [], []
    for window in sorted(windows, key=lambda w: -abs(w[1] - w[0])):
        at = 0.5 * (window[0] + window[1])
        if all(abs(at - other) >= room for other in placed):
            placed.append(at)
            chosen.append(window)
    return chosen


def attractor_bifurcations(bifurcations: list) -> list:
    """The bifurcations a diagram marks: those of the simulated attractor (what only
    simulation sees) and those of stable orbits (|μ₁| ≤ 1 at the point, which includes
    every period-doubling and fold of a stable branch). The events of unstable orbits
    stay in the table and the file."""
    return [b for b in bifurcations if b.branch < 0 or not np.isfinite(b.mu1.real)
            or abs(b.mu1) <= 1.0 + 1e-6]


#: Least gap between two labels of the strip above a sweep's panel (a), in axis widths.
LABEL_GAP = 0.03
#: Rows of the strip at most (labels beyond a full strip: the table has them all).
LABEL_ROWS = 3


def spread(wanted: np.ndarray, gap: float) -> np.ndarray:
    """Positions in [0, 1] as near ``wanted`` (sorted) as they can be with ``gap`` between
    neighbours: pushed right where they crowd, then back left from the right edge."""
    out = np.clip(np.asarray(wanted, float), 0.0, 1.0)
    for i in range(1, out.size):
        out[i] = max(out[i], out[i - 1] + gap)
    if out.size and out[-1] > 1.0:
        out[-1] = 1.0
        for i in range(out.size - 2, -1, -1):
            out[i] = min(out[i], out[i + 1] - gap)
    return out


def _label_strip(ax, marked: list, values) -> None:
    """The bifurcations' labels in a strip above ``ax`` (the sweep's panel (a)), in up to
    LABEL_ROWS rows, each row spread so that no two labels touch, with a leader line from
    each label down to its value: they cannot collide with each other, with the data or
    with the windows' labels inside the panel."""
    if not marked or values.size < 2:
        return
    lo, hi = ax.get_xlim()  # the data's limits with their margins, fixed from here on
    ax.set_xlim(lo, hi)
    order = sorted(marked, key=lambda b: b.param)
    at = np.array([(b.param - lo) / (hi - lo) for b in order])
    capacity = int(0.95 * LABEL_ROWS / LABEL_GAP)
    every = len(order)
    if len(order) > capacity:  # too many: a subset spread over the axis, not the first ones
        keep, last = [], -np.inf
        for i, a in enumerate(at):
            if a - last >= LABEL_GAP / LABEL_ROWS:
                keep.append(i)
                last = a
        keep = keep[::int(np.ceil(len(keep) / capacity))]
        order, at = [order[i] for i in keep], at[keep]
    rows = int(min(LABEL_ROWS, max(1, np.ceil(len(order) * LABEL_GAP / 0.95))))
    kept = len(order)
    for row in range(rows):
        mine = [i for i in range(kept) if i % rows == row]
        placed = spread(at[mine], LABEL_GAP)
        height = 1.03 + 0.07 * row
        for i, x in zip(mine, placed):
            ax.plot([x, at[i]], [height - 0.005, 1.0], transform=ax.transAxes, c="0.45",
                    lw=0.5, clip_on=False)
            ax.text(x, height, order[i].label, transform=ax.transAxes, ha="center",
                    va="bottom", fontsize=7, fontweight="bold", clip_on=False)
    if kept < every:
        ax.text(1.0, 1.03 + 0.07 * rows, f"{kept} of {every} labelled; all in the table",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=7)


def plot_sweep(result, path=None):
    """The paper's bifurcation figure: (a) Σ_n strobe x, (b) Σ_p/Σ_q and (c) Σ_r/Σ_s
    crossing velocities towards the back side, (d) the TLE, on one parameter axis."""
    plt = _pyplot()
    from taichi_gear.conventions import SYMBOLS

    p = result.params
    values = result.values
    fig, axes = plt.subplots(4, 1, figsize=(8.0, 10.0), sharex=True, constrained_layout=True)
    size = float(np.clip(600.0 / max(values.size, 1), 0.6, 8.0))  # dots grow as points thin
    dot = {"s": size, "lw": 0, "rasterized": True}
    m = result.strobe.shape[1]
    branch_handles = _draw_branches(axes[0], getattr(result, "branches", None))
    axes[0].scatter(np.repeat(values, m), result.strobe[:, :, 0].ravel(), c="k", **dot)
    _robust_scale(axes[0], result.strobe[:, :, 0])
    axes[0].set_ylabel("$x$ at $t = mT$\n($\\Sigma_n$)")
    for ax, pair in ((axes[1], ("p", "q")), (axes[2], ("r", "s"))):
        line = {"p": "D_s", "r": "D_d"}[pair[0]]
        handles, shown = [], []
        # the first line's dots larger, under the second's: both stay visible where they meet
        for name, colour, sign, grow in zip(pair, SECTION_COLOURS, "+-", (2.0, 1.0)):
            s = result.sections[name]
            back = s["direction"] < 0
            hits = back.sum(axis=1)
            if hits.sum() == 0:
                continue
            ax.scatter(np.repeat(values, hits), s["v"][back], c=colour,
                       **{**dot, "s": grow * size, "alpha": 0.45 if grow > 1 else 1.0})
            shown.append(s["v"][back])
            handles.append(plt.Line2D([], [], ls="none", marker="o", ms=4, c=colour,
                                      label=f"$\\Sigma_{name}$: $x = {sign}{line}$"))
        if shown:
            _robust_scale(ax, np.concatenate(shown))
            ax.legend(handles=handles, fontsize=7, loc="lower right", ncol=2,
                      bbox_to_anchor=(1.0, 1.0), frameon=False, borderaxespad=0.1)
        else:
            ax.text(0.5, 0.5, f"no crossing of $x = \\pm {line}$ towards the back side",
                    transform=ax.transAxes, ha="center", va="center", fontsize=8)
        ax.set_ylabel(f"$\\dot x$ at $x = \\pm {line}$\n($\\Sigma_{pair[0]}$, $\\Sigma_{pair[1]}$)")
    axes[3].plot(values, result.tle, c="k", lw=0.8, marker="." if values.size < 50 else None)
    if values.size == 1:  # a one-point sweep: a window around its value
        axes[3].set_xlim(*cell_edges(values))
    axes[3].axhline(0.0, c="C3", lw=0.8, ls="--")
    axes[3].set_ylabel("TLE")
    arrow_text = {"up": "→ swept upwards", "down": "← swept downwards"}[result.direction]
    axes[3].set_xlabel(f"{SYMBOLS[result.param]}   ({arrow_text}"
                       + (", each point from the last one's end state)" if result.follow
                          else ", every point from the same start)"))
    _label_windows(axes[0], periodic_windows(values, result.code, result.kind))
    if branch_handles:  # below the panels: off the data
        fig.legend(handles=branch_handles, fontsize=7, loc="outside lower center", ncol=4,
                   frameon=False, title="panel (a)", title_fontsize=7)
    marked = attractor_bifurcations(getattr(result, "bifurcations", []))
    for b in marked:  # dots on the attractor, lines through the other panels
        axes[0].plot(b.param, b.x, "o", ms=6, mfc="k", mec="w", zorder=5)
        for ax in axes[1:]:
            ax.axvline(b.param, c="0.6", lw=0.5, ls=":", zorder=0)
    _label_strip(axes[0], marked, values)
    for ax, letter in zip(axes, "abcd"):
        _panel_letter(ax, letter)
    fixed = ", ".join(f"{SYMBOLS[k]} = {getattr(p, k):g}" for k in ("omega", "F", "eps")
                      if k != result.param)
    arrow = {"up": "→", "down": "←"}[result.direction]
    follow = f"following {arrow}" if result.follow else "no following"
    n = result.numerics
    fig.suptitle(f"{p.label()}: {fixed}; {follow}\n{n.transient} + {n.record} "
                 f"mesh periods, {n.integrator_words(short=True)}; shaded: the widest "
                 "periodic windows", fontsize=10)
    return _saved(fig, path, 150)


#: Fixed colours of the aperiodic kinds and of the points not computed. No periodic code
#: can get them: code_colour draws from saturated colours outside the pinks.
KIND_COLOURS = {"chaos": "#000000", "quasi-periodic": "#5a5a5a", "unresolved": "#9a9a9a",
                "quasi-periodic/unresolved": "#9a9a9a",  # files of earlier versions
                "diverged": "#e377c2"}
#: The periodic codes beyond MAX_CODE_COLOURS, lumped: a pale yellow at ΔE ≥ 30 from every
#: other colour (its beige before was ΔE 16 from white and close to 1-2-0-0-0's peach).
OTHER_CODES_COLOUR = "#f5f0a0"
NOT_COMPUTED_COLOUR = "#ffffff"
MAX_CODE_COLOURS = 14
#: The codes met most often in this model, each with a colour of its own (tab20 without its
#: pinks and greys, which the fixed categories use); any other code gets a colour from
#: its hash (code_colour).
COMMON_CODES = ("1-1-1-1-1", "1-1-0-1-0", "3-1-1-1-1", "2-1-1-1-1", "1-1-0-0-0", "2-1-0-1-0",
                "2-2-0-2-0", "1-0-0-0-0", "2-2-1-2-1", "1-2-0-0-0", "4-3-0-3-0", "2-2-2-2-2",
                "1-1-1-1-0", "3-3-0-3-0", "2-1-0-0-0", "4-1-1-1-1")
COMMON_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                  "#bcbd22", "#17becf", "#aec7e8", "#ffbb78", "#98df8a", "#637939",
                  "#c5b0d5", "#c49c94", "#9edae5", "#393b79")  # tab10's first, then lighter
#: (2-2-2-2-2 has tab20b's dark olive, the farthest from all the others, not tab20's
#: light red: that read as diverged's pink.)


#: The least CIE76 colour difference ΔE between a rare code's colour and any colour of
#: the common codes and fixed categories (ΔE ≈ 2 is just noticeable; 30 is another colour;
#: a map crowded with rare codes gets the farthest of 256 candidates).
RESERVED_DISTANCE = 30.0


def lab(colour: str) -> np.ndarray:
    """CIE L*a*b* (D65) of an sRGB hex colour."""
    rgb = np.array([int(colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    linear = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                    [0.0193, 0.1192, 0.9505]]) @ linear / np.array([0.9505, 1.0, 1.089])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def _hashed_colour(h: int) -> str:
    """A saturated colour from a hash: hues from red to violet, not the pinks (290°–345°)
    of ``diverged``."""
    import colorsys

    hue = (h % 290) / 360.0
    saturation = (0.55, 0.75, 0.95)[(h >> 9) % 3]
    value = (0.55, 0.75, 0.9)[(h >> 12) % 3]
    r, g, b = colorsys.hsv_to_rgb(hue, saturation, value)
    return f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"


def code_colour(code: str, avoid: np.ndarray | None = None) -> str:
    """The colour of a periodic code in every map: one of COMMON_COLOURS for the common
    codes; else the first colour from the CRC-32 of the code (then of ``code#1``,
    ``code#2``, …) that lies at least RESERVED_DISTANCE from every common code's colour
    and every fixed category's, so that a rare code never passes for 3-1-1-1-1's green or
    diverged's pink. ``avoid`` (L*a*b* rows): colours a map has already given to its more
    frequent codes, kept as far away (map_categories), so that two rare codes of one map
    never look alike; a rare code's colour then differs only in the maps where it
    would."""
    import zlib

    if code in COMMON_CODES:
        return COMMON_COLOURS[COMMON_CODES.index(code)]
    reserved = _reserved_lab() if avoid is None or not len(avoid) else np.vstack(
        [_reserved_lab(), avoid])
    best, best_gap = "", -1.0
    for attempt in range(256):
        colour = _hashed_colour(zlib.crc32(code.encode() if attempt == 0 else
                                           f"{code}#{attempt}".encode()))
        gap = float(np.min(np.linalg.norm(reserved - lab(colour), axis=1)))
        if gap >= RESERVED_DISTANCE:
            return colour
        if gap > best_gap:  # none far enough (a map crowded with rare codes): the farthest
            best, best_gap = colour, gap
    return best


@functools.cache
def _reserved_lab() -> np.ndarray:
    """L*a*b* of the colours no rare code may come near (code_colour)."""
    colours = (*COMMON_COLOURS, *KIND_COLOURS.values(), OTHER_CODES_COLOUR, NOT_COMPUTED_COLOUR)
    return np.array([lab(c) for c in colours])


def share_text(count: int, total: int) -> str:
    """A share in per cent for a legend: one decimal, "<0.1%" for a few cells of many."""
    share = 100.0 * count / max(total, 1)
    return "<0.1%" if 0 < share < 0.05 else f"{share:.1f}%"


#: What a map's title says of its numerics (Numerics.counting).
COUNTING_WORDS = {"sections": "p-q-r-s: section-line crossings",
                  "events": "p-q-r-s: meshing-state entries"}


def map_categories(code_table, code_index) -> tuple[np.ndarray, list, list]:
    """The colour of every cell of a code map, as in every figure and the explorer:
    (category (…) index into ``colours``, colours, legend labels). The MAX_CODE_COLOURS
    most frequent periodic codes get their code_colour, the aperiodic kinds their
    KIND_COLOURS, the other periodic codes OTHER_CODES_COLOUR, and cells not computed
    (index −1) NOT_COMPUTED_COLOUR, the last colour; labels name the colours in order
    (the last only where some cell is not computed)."""
    table = list(code_table)
    valid = code_index >= 0
    counts = np.bincount(code_index[valid].ravel(), minlength=len(table))
    cells = max(code_index.size, 1)  # the shares are of all cells: the legend sums to 100%
    periodic = [i for i in np.argsort(-counts) if counts[i] and table[i] not in KIND_COLOURS]
    shown = periodic[:MAX_CODE_COLOURS]
    colours, labels, lookup = [], [], {}
    for i in shown:  # most frequent first: a rare code keeps clear of those before it
        lookup[i] = len(colours)
        chosen = np.array([lab(c) for c in colours]).reshape(-1, 3)
        colours.append(code_colour(table[i], avoid=chosen))
        labels.append(f"{table[i]} ({share_text(counts[i], cells)})")
    for name, colour in KIND_COLOURS.items():
        if name in table and counts[table.index(name)]:
            lookup[table.index(name)] = len(colours)
            colours.append(colour)
            labels.append(f"{name} ({share_text(counts[table.index(name)], cells)})")
    other = len(colours)
    if len(periodic) > len(shown):
        colours.append(OTHER_CODES_COLOUR)
        labels.append(f"{len(periodic) - len(shown)} other periodic codes")
    colours.append(NOT_COMPUTED_COLOUR)  # not computed (an interrupted map)
    if not valid.all():
        labels.append(f"not computed ({share_text(int((~valid).sum()), cells)})")
    by_index = np.array([lookup.get(i, other) for i in range(len(table))] + [len(colours) - 1])
    return by_index[code_index], colours, labels  # index −1 picks the last entry


#: How each kind of bifurcation curve is drawn over a map: colour and line style (grazings
#: by their line).
CURVE_STYLES = {"period-doubling": ("black", "-"), "fold": ("#7b3294", "--"),
                "grazing Ds": ("#d7191c", ":"), "grazing -Ds": ("#fdae61", ":"),
                "grazing Dd": ("#2c7bb6", ":"), "grazing -Dd": ("#abd9e9", ":")}


#: The colours of the boundaries between differing cells that no curve crosses, by why
#: (analysis.curve_seeds.BOUNDARY_REASONS); the rest in grey.
BOUNDARY_COLOURS = {"coexisting attractors": "#ff00ff", "orbit ends": "#00b050",
                    "unseen instability": "#ff8c00"}


#: The opacity of a curve's parts that the map cannot show (an unstable orbit's, or where
#: the other multiplier is outside the unit circle).
UNSEEN_ALPHA = 0.45


def draw_boundaries(ax, table, cell: tuple) -> list:
    """The boundaries between differing cells with no curve across them (the cell edge
    between the two cells, ``cell`` = (dx, dy) apart), one colour per reason; returns
    their legend handles, with their counts."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    b = table.boundaries
    if b is None or not len(b["reason"]):
        return []
    dx, dy = cell
    along_x = b["along"] == "x"
    x, y = b["x_value"], b["y_value"]
    half = np.where(along_x, 0.5 * dy, 0.0), np.where(along_x, 0.0, 0.5 * dx)
    segments = np.stack([np.column_stack([x - half[1], y - half[0]]),
                         np.column_stack([x + half[1], y + half[0]])], axis=1)
    handles = []
    named = list(BOUNDARY_COLOURS)
    groups = [(reason, b["reason"] == reason) for reason in named]
    groups.append(("other", ~np.isin(b["reason"], named)))
    for reason, mine in groups:
        if mine.any():
            colour = BOUNDARY_COLOURS.get(reason, "0.45")
            ax.add_collection(LineCollection(segments[mine], colors=colour, linewidths=0.6,
                                             alpha=0.6))
            handles.append(Line2D([], [], color=colour, linewidth=1.2,
                                  label=f"no curve: {reason} ({int(mine.sum())})"))
    return handles


def draw_curves(axes, table, legend_axis, cell: tuple | None = None) -> None:
    """The bifurcation curves of a map (a CurveTable) over each of ``axes``, one style per
    kind, each edged in white so that it shows on any colour, with a legend below the
    figure of ``legend_axis``; thinner where the bifurcation cannot be
    seen in the map (its orbit, or the other multiplier, unstable). With the map's cell
    size ``cell``, the boundaries no curve crosses too, over ``legend_axis``
    (draw_boundaries)."""
    from matplotlib import patheffects
    from matplotlib.lines import Line2D

    edge = [patheffects.withStroke(linewidth=2.2, foreground="white")]
    seen = {}
    for c in range(table.count):
        rows = table.rows(c)
        d = {k: v[rows] for k, v in table.data.items()}
        label = d["kind"][0] + (f" {d['line'][0]}" if d["line"][0] else "")
        colour, style = CURVE_STYLES.get(label, ("0.3", "-."))
        stable = d["stable"].astype(bool)
        for ax in axes:  # what the map cannot show stays faint, so the regions read
            for part, width, alpha in ((stable, 1.2, 1.0), (~stable, 0.5, UNSEEN_ALPHA)):
                if part.any():
                    ax.plot(np.where(part, d["x_value"], np.nan),
                            np.where(part, d["y_value"], np.nan), color=colour,
                            linestyle=style, linewidth=width, alpha=alpha,
                            path_effects=edge if width > 1 else None)
        seen[label] = (colour, style)
    handles = [Line2D([], [], color=c, linestyle=s, linewidth=1.4, label=lab, path_effects=edge)
               for lab, (c, s) in sorted(seen.items())]
    if cell is not None:
        handles += draw_boundaries(legend_axis, table, cell)
    legend_axis.figure.legend(handles=handles, fontsize=7, loc="outside lower center",
                              ncol=5, framealpha=0.9, title_fontsize=7,
                              title="curves (thin, faint: not seen in the map), and the "
                              "boundaries between differing cells that no curve crosses")


def increasing_axes(*axes) -> None:
    """Axes that read upwards and to the right, whatever the order of a map's values (an
    axis given as F:0.2:0.02:… is drawn from 0.02 up, its cells where they belong)."""
    for ax in axes:
        ax.set_xlim(sorted(ax.get_xlim()))
        ax.set_ylim(sorted(ax.get_ylim()))


def plot_map(result, path=None, first_panel=None):
    """Categorical map of the codes (most frequent codes in their own colours) beside the
    TLE map; with several initial conditions a third panel counts coexisting attractors.
    ``first_panel(ax, result, extent)``, where given, draws the first panel instead (a
    basin's attractors: map_plots.draw_basin)."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap, TwoSlopeNorm
    from matplotlib.patches import Patch

    from taichi_gear.conventions import STATE_AXES, SYMBOLS

    x, y = result.x, result.y
    extent = (*cell_edges(x.values), *cell_edges(y.values))
    category, colours, labels = map_categories(result.code_table, result.code_index)

    panels = 3 if result.ics.count > 1 else 2
    fig, axes = plt.subplots(1, panels, figsize=(6.2 * panels, 5.6), constrained_layout=True)
    fig.get_layout_engine().set(w_pad=0.1)  # clear room between the legend and panel (b)
    ax = axes[0]
    if first_panel is not None:
        first_panel(ax, result, extent)
    else:
        ax.imshow(category, origin="lower", extent=extent, aspect="auto",
                  interpolation="nearest", cmap=ListedColormap(colours), vmin=-0.5,
                  vmax=len(colours) - 0.5)
        ax.legend(handles=[Patch(facecolor=c, edgecolor="0.6", label=lab)
                           for c, lab in zip(colours, labels)],
                  fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), framealpha=0.9)
        k = result.ics.count
        ax.set_title("n-p-q-r-s code" + (f" of the attractor most of the {k} initial states "
                                         "reach" if k > 1 else ""), fontsize=10)
    tle = result.tle
    finite = np.isfinite(tle)
    ax2 = axes[1]
    if finite.any():
        lim = float(np.nanmax(np.abs(tle)))
        cmap = plt.get_cmap("RdBu_r").with_extremes(bad="#bdbdbd")  # no value: not white
        im = ax2.imshow(np.ma.masked_invalid(tle), origin="lower", extent=extent,
                        aspect="auto", interpolation="nearest", cmap=cmap,
                        norm=TwoSlopeNorm(0.0, -lim - 1e-12, lim + 1e-12))
        fig.colorbar(im, ax=ax2, label="top Lyapunov exponent, per unit of $t = \\omega_n\\tau$"
                     + (" (grey: no value)" if not finite.all() else ""))
    else:
        ax2.text(0.5, 0.5, "no TLE computed (--no-lyapunov, or no point finished)",
                 transform=ax2.transAxes, ha="center", va="center", fontsize=9)
    ax2.set_title("top Lyapunov exponent", fontsize=10)
    if panels == 3:
        n_max = max(int(result.n_attractors.max()), 1)
        im = axes[2].imshow(result.n_attractors, origin="lower", extent=extent, aspect="auto",
                            interpolation="nearest", cmap=plt.get_cmap("viridis", n_max),
                            vmin=0.5, vmax=n_max + 0.5)
        fig.colorbar(im, ax=axes[2], label="attractors found", ticks=range(1, n_max + 1))
        axes[2].set_title(f"coexisting attractors ({result.ics.count} initial states)",
                          fontsize=10)
    if getattr(result, "curves", None) is not None and result.curves.count:
        cell = tuple(abs(a.stop - a.start) / max(a.num - 1, 1) for a in (x, y))
        draw_curves(axes[:2], result.curves, axes[0], cell=cell)
    for a in axes:
        a.set_xlabel(SYMBOLS[x.name])
        a.set_ylabel(SYMBOLS[y.name])
    increasing_axes(*axes)
    p = result.params
    fixed = ", ".join(f"{SYMBOLS[k]} = {getattr(p, k):g}" for k in ("omega", "F", "eps")
                      if k not in (x.name, y.name))
    if {x.name, y.name} & set(STATE_AXES):  # a map over the initial state: the rest of it
        fixed += "".join(f", {SYMBOLS[k]} = {getattr(result.numerics, k):g}"
                         for k in STATE_AXES if k not in (x.name, y.name))
    done = int(result.tile_done.sum())
    status = ("" if result.complete else
              f" (incomplete: {done} of {result.tile_done.size} tiles computed)")
    n = result.numerics
    steps = n.integrator_words()
    fig.suptitle(f"{p.label()}: {fixed}{status}\n{n.transient} + {n.record} mesh "
                 f"periods, {steps}, TLE {'on' if n.lyapunov else 'off'}, "
                 f"{COUNTING_WORDS.get(n.counting, n.counting)}", fontsize=11)
    return _saved(fig, path, 150)


def cell_edges(values) -> tuple[float, float]:
    """The outer edges of the cells centred on ``values`` (a linear axis); a one-point
    axis gets a cell 10% of its value wide (or 0.1 at 0), so that it is drawn."""
    if values.size > 1:
        half = (values[-1] - values[0]) / (values.size - 1) / 2
        return float(values[0] - half), float(values[-1] + half)
    half = 0.05 * abs(values[0]) or 0.05
    return float(values[0] - half), float(values[0] + half)
