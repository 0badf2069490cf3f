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

    from .single_point import STATE_NAMES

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
