"""The trajectory figure: the phase portrait with its Poincaré points and contact lines,
the Poincaré section, x over the last periods, its spectrum, and the meshing force
(``TrajectoryResult.plot``). It draws a results object; nothing here computes dynamics."""

from __future__ import annotations

import numpy as np

from taichi_gear.conventions import (
    STATE_DOUBLE_BACK,
    STATE_DOUBLE_DRIVE,
    STATE_SINGLE_BACK,
    STATE_SINGLE_DRIVE,
)

from .plotting import (
    STATE_COLOURS,
    _contact_lines,
    _panel_letter,
    _pyplot,
    _saved,
    _state_line,
    _uniform,
)

#: Mesh periods drawn in panels (a), (c), (e) of a trajectory, at least (whole multiples
#: of a periodic orbit's n); the spectrum (d) takes the whole history.
SHOWN_PERIODS = 5
#: Highest multiple of ω the spectrum shows.
SPECTRUM_ORDERS = 6


def orbit_period(result) -> int:
    """The period n of a periodic orbit, 1 for any other motion: the figure's windows are
    whole multiples of it."""
    return int(result.n) if result.kind == 0 and result.n > 0 else 1


def shown_periods(result) -> int:
    """The last mesh periods panels (a), (c), (e) draw: SHOWN_PERIODS, rounded up to whole
    periods of a periodic orbit, at most the history."""
    n = orbit_period(result)
    return min(-(-SHOWN_PERIODS // n) * n, max(result.numerics.history_periods, 1))


def spectrum(result) -> tuple[np.ndarray, np.ndarray, int]:
    """(orders, amplitudes, periods) of the amplitude spectrum of x over the history's last
    whole multiple of a periodic orbit's n periods (all of it otherwise), resampled on
    equal times and tapered by a Hann window (amplitudes scaled by the window's sum, so
    that a pure tone reads its amplitude); orders in multiples of the mesh frequency ω."""
    h, period = result.history, result.params.period
    cycles = h["t"] / period
    available = round(float(cycles[-1] - cycles[0]))
    n = orbit_period(result)
    periods = max(available // n * n, min(available, 1))
    samples = int(8 * len(cycles) * periods / max(available, 1))
    window = cycles >= cycles[-1] - periods
    t_u, x_u = _uniform(cycles[window], h["x"][window], samples)
    taper = np.hanning(samples)
    amplitude = np.abs(np.fft.rfft((x_u - x_u.mean()) * taper)) * 2 / taper.sum()
    orders = np.fft.rfftfreq(samples, d=(t_u[1] - t_u[0]))
    return orders, amplitude, periods


def sign_change_note(force, state) -> str | None:
    """What panel (e) says where F_m has the sign of the other side in contact: the damping
    term ξv of f (MODEL.md §2) while the teeth separate, since contact ends at x = ±D,
    not where F_m = 0. None where it does not."""
    drive = np.isin(state, (STATE_DOUBLE_DRIVE, STATE_SINGLE_DRIVE))
    back = np.isin(state, (STATE_SINGLE_BACK, STATE_DOUBLE_BACK))
    parts = []
    if np.any(drive & (force < 0)):
        parts.append(f"$F_m$ down to {float(force[drive].min()):.3g} in drive-side contact")
    if np.any(back & (force > 0)):
        parts.append(f"up to {float(force[back].max()):+.3g} in back-side contact")
    if not parts:
        return None
    return (", ".join(parts) + ": the damping $\\xi v$ while the teeth separate "
            "(contact ends at $x = \\pm D$, not at $F_m = 0$)")


def _history_panels(ax_x, ax_spec, ax_force, result) -> None:
    """Panels (c)–(e) of ``plot_trajectory``: x over the last periods (with the contact
    lines that lie near it, labelled), its spectrum over the whole history, F_m."""
    p, h = result.params, result.history
    if not h:
        for ax in (ax_x, ax_spec, ax_force):
            ax.text(0.5, 0.5, "no history recorded (history_periods = 0)", ha="center",
                    va="center", transform=ax.transAxes, fontsize=9)
        return
    cycles = h["t"] / p.period
    last = cycles >= cycles[-1] - shown_periods(result)
    _state_line(ax_x, cycles[last], h["x"][last], h["state"][last])
    x = h["x"][last][np.isfinite(h["x"][last])]
    span = max(float(np.ptp(x)), 1e-3) if x.size else 1.0
    lo, hi = (float(x.min()) - 0.3 * span, float(x.max()) + 0.3 * span) if x.size else (-1, 1)
    beyond = []
    # the Ds labels outside their pair, the Dd ones inside: the lines lie close together
    for name, level, style, side in (("+D_s", p.Ds, "--", "bottom"), ("+D_d", p.Dd, ":", "top"),
                                     ("-D_d", -p.Dd, ":", "bottom"),
                                     ("-D_s", -p.Ds, "--", "top")):
        if lo <= level <= hi:
            ax_x.axhline(level, lw=0.6, c="0.5", ls=style)
            ax_x.text(1.0, level, f" ${name}$", transform=ax_x.get_yaxis_transform(),
                      fontsize=7, va=side, ha="left", color="0.35")
        else:
            beyond.append(f"${name}$")
    if beyond:
        ax_x.text(0.99, 0.02, "beyond: " + ", ".join(beyond), transform=ax_x.transAxes,
                  ha="right", va="bottom", fontsize=7)
    ax_x.set_xlabel("time in mesh periods $t/T$")
    ax_x.set_ylabel("$x$")
    orders, amplitude, periods = spectrum(result)
    keep = (orders > 0) & (orders <= SPECTRUM_ORDERS + 0.5)  # the last multiple's peak whole
    for k in range(1, SPECTRUM_ORDERS + 1):
        ax_spec.axvline(k, color="0.85", lw=0.6, zorder=0)
    ax_spec.semilogy(orders[keep], np.maximum(amplitude[keep], 1e-12), c="k", lw=0.9)
    ax_spec.set_xticks(range(SPECTRUM_ORDERS + 1))
    ax_spec.set_xlim(0, SPECTRUM_ORDERS + 0.5)
    ax_spec.set_xlabel("frequency / mesh frequency $\\omega$ (grey: multiples of $\\omega$)")
    ax_spec.set_ylabel("amplitude of $x$")
    ax_spec.set_title(f"spectrum of $x$ over the last {periods} periods (Hann window, "
                      f"resolution $\\omega$/{periods})", fontsize=9)
    _state_line(ax_force, cycles[last], h["Fm"][last], h["state"][last])
    ax_force.axhline(0.0, lw=0.6, c="0.5")
    note = sign_change_note(h["Fm"][last], h["state"][last])
    if note:
        ax_force.text(0.995, 0.97, note, transform=ax_force.transAxes, ha="right", va="top",
                      fontsize=7, color="0.3",
                      bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1})
    ax_force.set_xlabel("time in mesh periods $t/T$")
    for ax in (ax_x, ax_force):
        ax.ticklabel_format(axis="x", useOffset=False, style="plain")


def plot_trajectory(result, path=None, d_range=None):
    """(a) phase portrait coloured by meshing state with the contact lines and the Poincaré
    points, (b) the Poincaré section (all recorded strobe points), (c) x over the last
    mesh periods, (d) the amplitude spectrum of x over them, (e) the meshing force.
    ``d_range``: (min, max) of the half-backlash D(φ) where it moves with the mesh phase
    (the ``paper`` preset), drawn as a band about each contact line."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    from taichi_gear.conventions import STATE_NAMES

    p = result.params
    h = result.history
    fig = plt.figure(figsize=(12.0, 11.0), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, height_ratios=[3, 2, 2])
    ax_phase, ax_map = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    ax_x, ax_spec = fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])
    ax_force = fig.add_subplot(grid[2, :])
    strobe = result.strobe[np.isfinite(result.strobe).all(axis=1)]
    visited = sorted({int(s) for s in h["state"] if 0 <= s < 5}) if h else []
    xs = np.concatenate([strobe[:, 0], h["x"] if h else []])
    moving = d_range
    if xs.size:
        span = max(float(np.ptp(xs)), 1e-3)
        lo, hi = float(xs.min()) - 0.08 * span, float(xs.max()) + 0.08 * span
    else:
        lo, hi = -1.2 * p.Ds, 1.2 * p.Ds
    marker = float(np.clip(5.0 * np.sqrt(100.0 / max(len(strobe), 1)), 0.6, 5.0))
    if h:
        last = h["t"] / p.period >= h["t"][-1] / p.period - shown_periods(result)
        _state_line(ax_phase, h["x"][last], h["v"][last], h["state"][last])
    ax_phase.plot(strobe[:, 0], strobe[:, 1], "o", ms=marker, mfc="none", mec="C3")
    ax_phase.set_xlim(lo, hi)
    outside = _contact_lines(ax_phase, p, lo, hi, moving)
    if outside:
        ax_phase.text(0.99, 0.02, "beyond the orbit: " + ", ".join(outside),
                      transform=ax_phase.transAxes, ha="right", va="bottom", fontsize=7)
    ax_phase.set_xlabel("$x$")
    ax_phase.set_ylabel("$\\dot x$")
    handles = [Line2D([], [], color=STATE_COLOURS[i], lw=2, label=STATE_NAMES[i])
               for i in visited]
    handles.append(Line2D([], [], ls="none", marker="o", mfc="none", mec="C3",
                          label="Poincaré points $t = mT$"))
    if moving is not None:
        handles.append(plt.Rectangle((0, 0), 1, 1, color="0.85", label="range of $\\pm D(\\varphi)$"))
    fig.legend(handles=handles, fontsize=8, loc="outside lower center", ncol=len(handles))
    _panel_letter(ax_phase, "a")

    ax_map.plot(strobe[:, 0], strobe[:, 1], ".", c="C3", ms=0.8 * marker)
    if len(strobe) and np.ptp(strobe, axis=0).max() < 1e-3 * max(hi - lo, 1e-9):
        # a periodic orbit's few points: in the coordinates of (a), not zoomed to nothing
        ax_map.set_xlim(lo, hi)
        ax_map.set_ylim(ax_phase.get_ylim())
    ax_map.ticklabel_format(useOffset=False)
    ax_map.set_xlabel("$x(mT)$")
    ax_map.set_ylabel("$\\dot x(mT)$")
    ax_map.set_title(f"Poincaré section: the {len(strobe)} recorded periods", fontsize=9)
    _panel_letter(ax_map, "b")

    _history_panels(ax_x, ax_spec, ax_force, result)
    ax_force.set_ylabel("meshing force $F_m$")
    _panel_letter(ax_x, "c")
    _panel_letter(ax_spec, "d")
    _panel_letter(ax_force, "e")
    n = result.numerics
    fig.suptitle(f"{p.label()}: $\\omega$ = {p.omega:g}, $F$ = {p.F:g}, "
                 f"$\\varepsilon$ = {p.eps:g};  code {result.code},  TLE = {result.tle:+.4g}\n"
                 f"{n.transient} + {n.record} mesh periods, "
                 + ("exact integrator (closed form), history" if n.integrator == "exact"
                    else "RK4,")
                 + f" {result.steps_per_period} steps per period", fontsize=10)
    return _saved(fig, path, 130)
