"""Figures in the style of the paper's: phase portraits with Poincaré points and the contact
lines, meshing-force histories. Every function takes a results object and returns the
matplotlib figure (written to ``path`` when given); nothing here computes dynamics."""

from __future__ import annotations

import numpy as np

#: One colour per meshing state (MODEL.md §3, history/state 0–4).
STATE_COLOURS = ("#1b5e20", "#66bb6a", "#9e9e9e", "#ef9a9a", "#b71c1c")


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
    colours = [STATE_COLOURS[int(s)] if 0 <= s < 5 else "k" for s in state[:-1]]
    ax.add_collection(LineCollection(segments, colors=colours, linewidths=1.0))
    ax.autoscale()


def plot_trajectory(result, path=None):
    """Phase portrait (x, dx/dt) with strobe points and ±Ds, ±Dd; F_m(t) below."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    from .conventions import STATE_NAMES

    p = result.params
    h = result.history
    fig, (ax_phase, ax_force) = plt.subplots(
        2, 1, figsize=(7.0, 8.0), gridspec_kw={"height_ratios": [3, 2]}, constrained_layout=True
    )
    if h:
        _state_line(ax_phase, h["x"], h["v"], h["state"])
    ax_phase.plot(result.strobe[:, 0], result.strobe[:, 1], "o", ms=4, mfc="none", mec="C3",
                  label="Poincaré points $t = mT$")
    for level, name, y, style in ((p.Ds, "D_s", 0.97, "--"), (p.Dd, "D_d", 0.03, ":")):
        for sign in (1, -1):
            ax_phase.axvline(sign * level, ls=style, lw=0.9, c="0.3")
            ax_phase.annotate(f"${'-' if sign < 0 else '+'}{name}$", (sign * level, y),
                              xycoords=("data", "axes fraction"), xytext=(3, 0),
                              textcoords="offset points", fontsize=8, va="center")
    ax_phase.set_xlabel("$x$")
    ax_phase.set_ylabel("$\\dot x$")
    title = (f"{p.model}, {p.preset}: $\\omega$ = {p.omega:g}, $F$ = {p.F:g}, "
             f"$\\varepsilon$ = {p.eps:g}\ncode {result.code},  TLE = {result.tle:+.4g}")
    ax_phase.set_title(title, fontsize=10)
    handles = [Line2D([], [], color=c, lw=2, label=n) for c, n in zip(STATE_COLOURS, STATE_NAMES)]
    handles.append(Line2D([], [], ls="none", marker="o", mfc="none", mec="C3",
                          label="Poincaré points"))
    ax_phase.legend(handles=handles, fontsize=7, loc="best", framealpha=0.8)

    if h:
        _state_line(ax_force, h["t"], h["Fm"], h["state"])
        ax_force.axhline(0.0, lw=0.6, c="0.5")
    ax_force.set_xlabel("dimensionless time $t$")
    ax_force.set_ylabel("meshing force $F_m$")
    ax_force.set_title(f"last {result.numerics.history_periods} mesh periods", fontsize=9)
    if path is not None:
        fig.savefig(path, dpi=130)
    return fig


def periodic_windows(values, codes, kinds, min_share=0.03):
    """(start, stop, code) of runs of one periodic code covering ≥ min_share of the sweep."""
    out = []
    n = len(codes)
    i = 0
    while i < n:
        j = i
        while j + 1 < n and codes[j + 1] == codes[i]:
            j += 1
        if kinds[i] == 0 and (j - i + 1) >= max(2, min_share * n):
            out.append((values[i], values[j], str(codes[i])))
        i = j + 1
    return out


def plot_sweep(result, path=None):
    """The paper's bifurcation figure: (a) Σ_n strobe x, (b) Σ_p/Σ_q and (c) Σ_r/Σ_s
    crossing velocities towards the back side, (d) the TLE, on one parameter axis."""
    plt = _pyplot()
    from .conventions import SYMBOLS

    p = result.params
    values = result.values
    fig, axes = plt.subplots(4, 1, figsize=(8.0, 10.0), sharex=True, constrained_layout=True)
    dot = {"s": 0.6, "lw": 0, "rasterized": True}
    m = result.strobe.shape[1]
    axes[0].scatter(np.repeat(values, m), result.strobe[:, :, 0].ravel(), c="k", **dot)
    axes[0].set_ylabel("$x$ at $t = mT$\n($\\Sigma_n$)")
    for ax, pair in ((axes[1], ("p", "q")), (axes[2], ("r", "s"))):
        for name, colour in zip(pair, ("C0", "C3")):
            s = result.sections[name]
            back = s["direction"] < 0
            hits = back.sum(axis=1)
            ax.scatter(np.repeat(values, hits), s["v"][back], c=colour, **dot)
        line = {"p": "D_s", "r": "D_d"}[pair[0]]
        ax.set_ylabel(f"$\\dot x$ at $x = \\pm {line}$\n($\\Sigma_{pair[0]}$, $\\Sigma_{pair[1]}$)")
        ax.legend(handles=[plt.Line2D([], [], ls="none", marker="o", ms=4, c=c,
                                      label=f"$\\Sigma_{n}$: $x = {sgn}{line}$")
                           for n, c, sgn in ((pair[0], "C0", "+"), (pair[1], "C3", "-"))],
                  fontsize=7, loc="best")
    axes[3].plot(values, result.tle, c="k", lw=0.8, marker="." if values.size < 50 else None)
    if values.size == 1:  # a one-point sweep: a window around its value
        axes[3].set_xlim(*_cell_edges(values))
    axes[3].axhline(0.0, c="C3", lw=0.8, ls="--")
    axes[3].set_ylabel("TLE")
    axes[3].set_xlabel(SYMBOLS[result.param])
    for lo, hi, code in periodic_windows(values, result.code, result.kind):
        axes[0].annotate(code, ((lo + hi) / 2, 0.98), xycoords=("data", "axes fraction"),
                         ha="center", va="top", fontsize=7, rotation=90,
                         bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1})
        axes[0].axvspan(lo, hi, color="0.92", zorder=0)
    fixed = ", ".join(f"{SYMBOLS[k]} = {getattr(p, k):g}" for k in ("omega", "F", "eps")
                      if k != result.param)
    arrow = {"up": "→", "down": "←"}[result.direction]
    follow = f"following {arrow}" if result.follow else "no following"
    fig.suptitle(f"{p.model}, {p.preset}: {fixed}; {follow}", fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig


#: Fixed colours of the aperiodic kinds and of the points not computed. No periodic code
#: can get them: code_colour draws from saturated colours outside the pinks.
KIND_COLOURS = {"chaos": "#000000", "quasi-periodic/unresolved": "#7f7f7f",
                "diverged": "#e377c2"}
OTHER_CODES_COLOUR = "#dbdb8d"  # the periodic codes beyond MAX_CODE_COLOURS, lumped
NOT_COMPUTED_COLOUR = "#ffffff"
MAX_CODE_COLOURS = 14
#: The codes met most often in this model, each with a colour of its own (tab20 without its
#: pinks and greys, which the fixed categories use); any other code gets a colour from
#: its hash (code_colour).
COMMON_CODES = ("1-1-1-1-1", "1-1-0-1-0", "1-1-0-0-0", "1-0-0-0-0", "2-1-0-1-0", "2-2-0-2-0",
                "2-1-1-1-1", "2-2-1-2-1", "3-1-1-1-1", "1-2-0-0-0", "4-3-0-3-0", "2-2-2-2-2",
                "1-1-1-1-0", "3-3-0-3-0", "2-1-0-0-0", "1-0-0-1-0")
COMMON_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                  "#bcbd22", "#17becf", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896",
                  "#c5b0d5", "#c49c94", "#9edae5", "#393b79")


def code_colour(code: str) -> str:
    """The colour of a periodic code in every map: one of COMMON_COLOURS for the common
    codes, else a saturated colour from the code's CRC-32, with hues from red to violet
    but not the pinks (290°–345°) of ``diverged``."""
    import colorsys
    import zlib

    if code in COMMON_CODES:
        return COMMON_COLOURS[COMMON_CODES.index(code)]
    h = zlib.crc32(code.encode())
    hue = (h % 290) / 360.0
    saturation = (0.55, 0.75, 0.95)[(h >> 9) % 3]
    value = (0.55, 0.75, 0.9)[(h >> 12) % 3]
    r, g, b = colorsys.hsv_to_rgb(hue, saturation, value)
    return f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"


def plot_map(result, path=None):
    """Categorical map of the codes (most frequent codes in their own colours) beside the
    TLE map; with several initial conditions a third panel counts coexisting attractors."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap, TwoSlopeNorm
    from matplotlib.patches import Patch

    from .conventions import SYMBOLS

    x, y = result.x, result.y
    extent = (*_cell_edges(x.values), *_cell_edges(y.values))
    table = list(result.code_table)
    valid = result.code_index >= 0
    counts = np.bincount(result.code_index[valid].ravel(), minlength=len(table))
    periodic = [i for i in np.argsort(-counts) if counts[i] and table[i] not in KIND_COLOURS]
    shown = periodic[:MAX_CODE_COLOURS]
    colours, labels, lookup = [], [], {}
    for i in shown:
        lookup[i] = len(colours)
        colours.append(code_colour(table[i]))
        labels.append(f"{table[i]} ({100 * counts[i] / max(valid.sum(), 1):.1f}%)")
    for name, colour in KIND_COLOURS.items():
        if name in table and counts[table.index(name)]:
            lookup[table.index(name)] = len(colours)
            colours.append(colour)
            labels.append(f"{name} ({100 * counts[table.index(name)] / valid.sum():.1f}%)")
    other = len(colours)
    if len(periodic) > len(shown):
        colours.append(OTHER_CODES_COLOUR)
        labels.append(f"{len(periodic) - len(shown)} other periodic codes")
    colours.append(NOT_COMPUTED_COLOUR)  # not computed (an interrupted map)
    if not valid.all():
        labels.append(f"not computed ({100 * (1 - valid.mean()):.0f}%)")
    category = np.full(result.code_index.shape, len(colours) - 1)
    for i in range(len(table)):
        category[result.code_index == i] = lookup.get(i, other)

    panels = 3 if result.ics.count > 1 else 2
    fig, axes = plt.subplots(1, panels, figsize=(6.2 * panels, 5.6), constrained_layout=True)
    ax = axes[0]
    ax.imshow(category, origin="lower", extent=extent, aspect="auto", interpolation="nearest",
              cmap=ListedColormap(colours), vmin=-0.5, vmax=len(colours) - 0.5)
    ax.legend(handles=[Patch(facecolor=c, edgecolor="0.6", label=lab)
                       for c, lab in zip(colours, labels)],
              fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), framealpha=0.9)
    ax.set_title("n-p-q-r-s code", fontsize=10)
    tle = result.tle
    finite = np.isfinite(tle)
    ax2 = axes[1]
    if finite.any():
        lim = float(np.nanmax(np.abs(tle)))
        im = ax2.imshow(tle, origin="lower", extent=extent, aspect="auto",
                        interpolation="nearest", cmap="RdBu_r",
                        norm=TwoSlopeNorm(0.0, -lim - 1e-12, lim + 1e-12))
        fig.colorbar(im, ax=ax2, label="top Lyapunov exponent")
    ax2.set_title("top Lyapunov exponent", fontsize=10)
    if panels == 3:
        n_max = max(int(result.n_attractors.max()), 1)
        im = axes[2].imshow(result.n_attractors, origin="lower", extent=extent, aspect="auto",
                            interpolation="nearest", cmap=plt.get_cmap("viridis", n_max),
                            vmin=0.5, vmax=n_max + 0.5)
        fig.colorbar(im, ax=axes[2], label="attractors found", ticks=range(1, n_max + 1))
        axes[2].set_title(f"coexisting attractors ({result.ics.count} initial states)",
                          fontsize=10)
    for a in axes:
        a.set_xlabel(SYMBOLS[x.name])
        a.set_ylabel(SYMBOLS[y.name])
    p = result.params
    fixed = ", ".join(f"{SYMBOLS[k]} = {getattr(p, k):g}" for k in ("omega", "F", "eps")
                      if k not in (x.name, y.name))
    done = int(result.tile_done.sum())
    status = ("" if result.complete else
              f" (incomplete: {done} of {result.tile_done.size} tiles computed)")
    fig.suptitle(f"{p.model}, {p.preset}: {fixed}{status}", fontsize=11)
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig


def _cell_edges(values) -> tuple[float, float]:
    """The outer edges of the cells centred on ``values`` (a linear axis); a one-point
    axis gets a cell 10% of its value wide (or 0.1 at 0), so that it is drawn."""
    if values.size > 1:
        half = (values[-1] - values[0]) / (values.size - 1) / 2
        return values[0] - half, values[-1] + half
    half = 0.05 * abs(values[0]) or 0.05
    return values[0] - half, values[0] + half


def plot_mesh_cycle(cycle, path=None):
    """The mesh parameters over one mesh cycle, in the manner of the paper's figures of
    stiffness and backlash along the line of action: stiffness models, the elastic parts of
    one tooth pair, backlash with its jumps at the zone switches, friction, friction
    factors, load sharing and the dimensionless tables."""
    plt = _pyplot()
    v, phase = cycle.values, cycle.phase
    split = cycle.geometry.contact_ratio - 1.0
    fig, axes = plt.subplots(3, 2, figsize=(11.0, 10.5), sharex=True, constrained_layout=True)

    def zones(ax):
        ax.axvspan(0.0, split, color="0.93", lw=0)
        ax.axvline(split, c="0.5", lw=0.6)

    def line(ax, name, label, scale=1.0, **style):
        for z in (0, 1):  # zone by zone: a jump stays a jump
            ax.plot(phase[z], v[name][z] * scale, label=label if z == 0 else None, **style)

    ax = axes[0, 0]
    zones(ax)
    for name, label, c in (("k_elastic_drive", "elastic $k_e$", "C0"),
                           ("k_thermal_drive", "temperature $k_t$", "C3"),
                           ("k_oil_drive", "oil film $k_{oil}$", "C2"),
                           ("k_mesh_drive", "comprehensive $k_m$", "k")):
        line(ax, name, label, c=c)
    ax.set_yscale("log")
    ax.set_ylabel("mesh stiffness (N/m)")
    ax.set_title("stiffness models, drive side (eq. 33–37)", fontsize=10)
    ax.legend(fontsize=8, loc="center right")

    ax = axes[0, 1]
    zones(ax)
    for name, c in (("bending", "C0"), ("shear", "C1"), ("axial", "C2"), ("fillet", "C4")):
        line(ax, f"k_{name}_1_drive", name, c=c)
    ax.axhline(cycle.hertz, c="C3", label="Hertzian")
    line(ax, "k_elastic_1_drive", "pair $k_e$", c="k", lw=1.8)
    ax.set_yscale("log")
    ax.set_ylabel("stiffness of one pair (N/m)")
    ax.set_title("elastic parts of the pair entering at φ = 0 (eq. 34)", fontsize=10)
    ax.legend(fontsize=8, ncol=2, loc="upper right")

    ax = axes[1, 0]
    zones(ax)
    line(ax, "backlash_drive", "backlash $d_0 + d$ (µm)", scale=1e6, c="C0")
    ax.set_ylabel("backlash (µm)")
    twin = ax.twinx()
    for z in (0, 1):
        twin.plot(phase[z], cycle.tables.D[z], c="C1", ls="--")
    twin.axhline(cycle.Ds, c="C1", lw=0.6, ls=":")
    twin.axhline(cycle.Dd, c="C1", lw=0.6, ls=":")
    twin.set_ylabel("dimensionless half-backlash $D$ (dashed)", color="C1")
    ax.set_title(f"backlash (eq. 31–32): $D_s$ = {cycle.Ds:.3f}, $D_d$ = {cycle.Dd:.3f}",
                 fontsize=10)

    ax = axes[1, 1]
    zones(ax)
    line(ax, "mu_1_drive", "$\\mu$, pair entering at φ = 0", c="C0")
    line(ax, "mu_2_drive", "$\\mu$, pair ahead", c="C1")
    ax.axhline(0.0, c="0.4", lw=0.6)
    ax.set_ylabel("friction coefficient $\\mu$")
    ax.set_title("EHL friction, drive side (eq. 39–41)", fontsize=10)
    ax.legend(fontsize=8)

    ax = axes[2, 0]
    zones(ax)
    line(ax, "h_drive", "$h_d$ (drive side)", c="C0")
    line(ax, "h_back", "$h_k$ (back side)", c="C3")
    ax.set_ylabel("friction factor $h$")
    ax.set_xlabel("mesh phase φ (shaded: double-tooth zone)")
    ax.legend(fontsize=8)

    ax = axes[2, 1]
    zones(ax)
    line(ax, "share_1_drive", "load share $L_1$", c="C0", ls="--")
    line(ax, "share_2_drive", "load share $L_2$", c="C1", ls="--")
    for z in (0, 1):
        ax.plot(phase[z], cycle.tables.k_drive[z], c="k", label="$k_d$ (dimensionless)" if z == 0 else None)
        ax.plot(phase[z], cycle.tables.k_back[z], c="0.5", ls=":", label="$k_k$" if z == 0 else None)
    ax.set_ylabel("load share, dimensionless stiffness")
    ax.set_xlabel("mesh phase φ (shaded: double-tooth zone)")
    ax.legend(fontsize=8)

    g = cycle.geometry
    fig.suptitle(f"mesh parameters: z = {g.teeth[0]}/{g.teeth[1]}, m = {cycle.pair.module_mm:g} mm, "
                 f"ε_m = {g.contact_ratio:.6f}, T_p = {cycle.pair.pinion_torque_nm:.4g} N·m, "
                 f"k_av = {cycle.stiffness_scale:.4g} N/m", fontsize=11)
    if path is not None:
        fig.savefig(path, dpi=130)
    return fig
