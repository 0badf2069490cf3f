"""Figures of maps beyond the code and TLE maps: a basin's cells coloured by attractor with
their strobe points (the first panel of a basin map's figure), basin fractions along a
parameter, and the periods each point of a staged map ran. Like
:mod:`taichi_gear.plotting`, it imports nothing of taichi_gear but the conventions and
plotting's colours."""

from __future__ import annotations

import numpy as np

from taichi_gear.plotting import KIND_COLOURS, _pyplot, _saved, code_colour, increasing_axes
from taichi_gear.wording import fraction_text

#: Marker of each attractor's strobe points over its basin, in order of the attractors.
ATTRACTOR_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "h", "<", ">", "p")
UNIDENTIFIED_COLOUR = "#c8c8c8"


def attractor_colours(codes) -> list[str]:
    """A colour per attractor of a basin, from their codes: its code's (code_colour, or the aperiodic kind's
    KIND_COLOURS); an attractor whose code an earlier one has gets that colour darkened
    (the second) or lightened (the third …), so that the two basins differ."""
    from matplotlib.colors import to_hex, to_rgb

    out, seen = [], {}
    for code in (str(c) for c in codes):
        base = np.array(to_rgb(KIND_COLOURS.get(code) or code_colour(code)))
        k = seen.get(code, 0)
        seen[code] = k + 1
        if k == 1:
            base = 0.55 * base
        elif k > 1:
            base = base + (1.0 - base) * min(0.25 * k, 0.8)
        out.append(to_hex(base))
    return out


def draw_basin(ax, result, extent) -> None:
    """A basin's cells coloured by attractor (legend: name, basin fraction ± its error, the
    marker of its strobe points), and each attractor's strobe points marked over it."""
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    basin = result.basin
    a = basin.attractors
    colours = attractor_colours(a.code) + [UNIDENTIFIED_COLOUR]
    shown = np.where(basin.label >= 0, basin.label, len(a))
    ax.imshow(shown, origin="lower", extent=extent, aspect="auto", interpolation="nearest",
              cmap=ListedColormap(colours), vmin=-0.5, vmax=len(colours) - 0.5)
    handles = []
    names = a.names()
    for i in range(len(a)):
        marker = ATTRACTOR_MARKERS[i % len(ATTRACTOR_MARKERS)]
        pts = a.strobe[i][np.all(np.isfinite(a.strobe[i]), axis=1)]
        if result.x.name == "v0":  # a basin drawn with v0 across
            pts = pts[:, ::-1]
        ax.plot(pts[:, 0], pts[:, 1], linestyle="none", marker=marker, markersize=7,
                markerfacecolor="white", markeredgecolor="black", markeredgewidth=1.3,
                zorder=5)
        outside = int(np.sum((pts[:, 0] < extent[0]) | (pts[:, 0] > extent[1])
                             | (pts[:, 1] < extent[2]) | (pts[:, 1] > extent[3])))
        note = "" if a.confirmed[i] or a.n[i] == 0 else ", orbit not confirmed"
        if outside:
            note += f", {outside} of {len(pts)} points outside"
        handle = (Patch(facecolor=colours[i], edgecolor="0.5"),
                  Line2D([], [], linestyle="none", marker=marker, markersize=6,
                         markerfacecolor="white", markeredgecolor="black"))
        text = f"{names[i]}: {fraction_text(a.fraction[i], a.fraction_error[i], a.cells[i])}{note}"
        handles.append((handle, text))
    if basin.unidentified > 0:
        handles.append((Patch(facecolor=UNIDENTIFIED_COLOUR, edgecolor="0.5"),
                        f"no attractor identified: {100 * basin.unidentified:.1f}%"))
    # below the basin, not beside it: beside, its long lines pushed the TLE panel away
    ax.legend([h for h, _ in handles], [lab for _, lab in handles], fontsize=7,
              loc="upper center", bbox_to_anchor=(0.5, -0.15), framealpha=0.9,
              title="basin of (strobe points)", title_fontsize=7)
    ax.set_xlim(extent[0], extent[1])  # the grid, whatever lies outside it
    ax.set_ylim(extent[2], extent[3])
    entropy = basin.entropy_text().replace("S_bb", "$S_{bb}$").replace("S_b", "$S_b$")
    entropy = entropy.replace(": no proof of a fractal boundary", "")
    ax.set_title(f"basins of attraction; {entropy};\nsafe ({'+'.join(basin.safe_states)}) "
                 f"{100 * basin.safe_fraction:.1f}%", fontsize=9)


def _percent(share: float) -> str:
    return f"{100 * share:.0f}%" if share >= 0.095 or share == 0 else f"{100 * share:.1f}%"


def plot_basin_fractions(result, path=None):
    """Basin fractions along a parameter (BasinSweep) as stacked areas, one per attractor
    (named by its code; the cells with no attractor on top, in grey), above the basin
    entropies S_b and S_bb with the ln 2 line, and the safe-basin fraction."""
    plt = _pyplot()
    from taichi_gear.conventions import SYMBOLS

    values = result.param.values
    done = result.value_done.astype(bool)
    colours = attractor_colours(name.split(" (")[0] for name in result.names)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9.5, 7.2), sharex=True,
                                      height_ratios=(2.2, 1), constrained_layout=True)
    x = values[done]
    stack = [result.fraction[done, a] for a in range(len(result.names))]
    labels = [f"{name} (up to {_percent(result.fraction[done, a].max())})"
              if done.any() else name for a, name in enumerate(result.names)]
    stack.append(result.unidentified[done])
    labels.append("no attractor identified")
    _stacked(top, x, stack, colours + [UNIDENTIFIED_COLOUR], labels)
    top.set_xlim(*_value_range(values))  # the whole sweep, however far it got
    top.set_ylim(0, 1)
    top.set_ylabel("basin fraction")
    handles, texts = top.get_legend_handles_labels()  # in the order of the stack, top first
    top.legend(handles[::-1], texts[::-1], fontsize=7, loc="upper left",
               bbox_to_anchor=(1.0, 1.0), framealpha=0.9, title="attractor",
               title_fontsize=7)
    nx, ny = (a.num for a in result.grid)
    top.set_title(f"basin fractions over {nx}×{ny} initial states "
                  f"({SYMBOLS['x0']}, {SYMBOLS['v0']}) in "
                  f"[{result.grid[0].start:g}, {result.grid[0].stop:g}] × "
                  f"[{result.grid[1].start:g}, {result.grid[1].stop:g}]", fontsize=10)
    bottom.plot(x, result.entropy[done], "o-", markersize=3, color="#1f77b4",
                label="basin entropy $S_b$")
    bottom.plot(x, result.boundary_entropy[done], "s-", markersize=3, color="#d62728",
                label="boundary basin entropy $S_{bb}$")
    bottom.axhline(np.log(2.0), color="0.3", linestyle="--", linewidth=0.9,
                   label="ln 2 (above: fractal boundary)")
    bottom.plot(x, result.safe_fraction[done], "^-", markersize=3, color="#2ca02c",
                label=f"safe fraction ({'+'.join(result.safe_states)})")
    bottom.set_ylabel("entropy (nats), fraction")
    bottom.set_xlabel(SYMBOLS[result.param.name])
    bottom.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), framealpha=0.9)
    p = result.params
    fixed = ", ".join(f"{SYMBOLS[k]} = {getattr(p, k):g}" for k in ("omega", "F", "eps")
                      if k != result.param.name)
    status = "" if result.complete else (f" (incomplete: {int(done.sum())} of "
                                         f"{done.size} values)")
    n = result.numerics
    fig.suptitle(f"{p.label()}: {fixed}{status}\n{n.transient} + {n.record} mesh "
                 f"periods, {n.integrator_words(short=True)}, {n.counting} counting",
                 fontsize=11)
    return _saved(fig, path, 150)


def _stacked(ax, x, stack, colours, labels) -> None:
    """Stacked areas over the values ``x``; one value is a stacked bar (an area over a
    single value would not show)."""
    if x.size != 1:
        ax.stackplot(x, *stack, colors=colours, labels=labels, edgecolor="white",
                     linewidth=0.4)
        return
    width = 0.5 * (_value_range(x)[1] - _value_range(x)[0])
    below = 0.0
    for values, colour, text in zip(stack, colours, labels):
        ax.bar(x, values, width=width, bottom=below, color=colour, label=text,
               edgecolor="white", linewidth=0.4)
        below = below + values


def _value_range(values) -> tuple:
    """The x range of a sweep's values; a single value in a window around it."""
    lo, hi = float(np.min(values)), float(np.max(values))
    if hi > lo:
        return lo, hi
    half = 0.05 * abs(lo) or 0.5
    return lo - half, lo + half


def plot_periods(result, path=None):
    """The mesh periods each point of a map ran (``periods_run``): a staged map stops a
    point that settled on its confirmed orbit early, so the picture shows where the
    dynamics is slow, at the boundaries of the map's regions."""
    plt = _pyplot()
    from taichi_gear.conventions import SYMBOLS
    from taichi_gear.plotting import cell_edges

    x, y = result.x, result.y
    periods = np.ma.masked_less(result.periods_run.astype(float), 0)
    fig, ax = plt.subplots(figsize=(7.4, 5.6), constrained_layout=True)
    extent = (*cell_edges(x.values), *cell_edges(y.values))
    cmap = plt.get_cmap("magma_r").with_extremes(bad="#ffffff")
    im = ax.imshow(periods, origin="lower", extent=extent, aspect="auto",
                   interpolation="nearest", cmap=cmap,
                   vmin=0, vmax=result.numerics.transient + result.numerics.record)
    fig.colorbar(im, ax=ax, label="mesh periods run")
    ax.set_xlabel(SYMBOLS[x.name])
    ax.set_ylabel(SYMBOLS[y.name])
    computed = result.periods_run >= 0
    settled = result.settled == 1
    mean = float(result.periods_run[computed].mean()) if computed.any() else float("nan")
    ax.set_title(f"periods run: mean {mean:.0f} of {result.numerics.transient} + "
                 f"{result.numerics.record}; {100 * settled.sum() / max(computed.sum(), 1):.1f}% "
                 "settled early on a confirmed orbit", fontsize=10)
    increasing_axes(ax)
    return _saved(fig, path, 150)


def plot_point_value(result, values: np.ndarray, label: str, logarithmic: bool = False,
                     path=None):
    """A value of each point (an engineering value, jobs.results.point_value) labelled
    ``label``: a colour map over a map's plane, or a curve along a sweep's parameter; white
    where it is undefined (diverged points, the impact speed without impacts). With
    ``logarithmic``, a value spanning more than a decade is drawn on a logarithmic scale."""
    plt = _pyplot()
    from matplotlib.colors import LogNorm

    from taichi_gear.conventions import SYMBOLS
    from taichi_gear.plotting import cell_edges

    finite = values[np.isfinite(values)]
    n = result.numerics
    words = (f"{n.transient} + {n.record} mesh periods, {n.integrator_words(short=True)}")
    fig, ax = plt.subplots(figsize=(7.4, 5.6), constrained_layout=True)
    if getattr(result, "y", None) is not None:  # a map
        x, y = result.x, result.y
        norm = None
        if logarithmic and finite.size and finite.min() > 0 \
                and finite.max() > 10 * finite.min():
            norm = LogNorm(vmin=finite.min(), vmax=finite.max())
        cmap = plt.get_cmap("viridis").with_extremes(bad="#ffffff")
        im = ax.imshow(np.ma.masked_invalid(values), origin="lower", aspect="auto",
                       extent=(*cell_edges(x.values), *cell_edges(y.values)),
                       interpolation="nearest", cmap=cmap, norm=norm)
        bar = fig.colorbar(im, ax=ax, label=label)
        if norm is not None:  # plain numbers on the logarithmic scale
            from matplotlib.ticker import FormatStrFormatter

            bar.ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
            bar.ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
        ax.set_xlabel(SYMBOLS[x.name])
        ax.set_ylabel(SYMBOLS[y.name])
        increasing_axes(ax)
    else:  # a sweep
        ax.plot(result.values, values, ".", markersize=3, color="#1f77b4")
        ax.set_xlabel(SYMBOLS[result.param])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    p = result.params
    ax.set_title(f"{label}\n{p.label()}; {words}", fontsize=10)
    return _saved(fig, path, 150)
