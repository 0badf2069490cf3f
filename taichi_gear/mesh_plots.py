"""The figure of a mesh cycle (``taichi-gear tables``): the mesh parameters over one cycle,
in the manner of the paper's figures of stiffness and backlash along the line of action."""

from __future__ import annotations

from taichi_gear.plotting import _panel_letter, _pyplot, _saved


def _mesh_cycle_lower_panels(axes, cycle, zones, line) -> None:
    """Panels (d)–(h) of ``plot_mesh_cycle``: backlash, friction, friction factors, load
    sharing and the dimensionless stiffness tables."""
    phase = cycle.phase
    ax = axes[1, 1]
    zones(ax)
    for z in (0, 1):
        ax.plot(phase[z], cycle.tables.D[z], c="C0")
    ax.axhline(cycle.Ds, c="C0", lw=0.6, ls=":")
    ax.axhline(cycle.Dd, c="C0", lw=0.6, ls=":")
    ax.set_ylabel("dimensionless half-backlash $D$")
    microns = 2e6 * cycle.length_scale  # D → backlash d0 + d in µm (eq. 31–32)
    ax.secondary_yaxis("right", functions=(lambda d: d * microns, lambda b: b / microns)
                       ).set_ylabel("backlash $d_0 + d$ (µm)")
    ax.set_title(f"backlash (eq. 31–32): $D_s$ = {cycle.Ds:.3f}, $D_d$ = {cycle.Dd:.3f} "
                 "(zone means, dotted)", fontsize=10)

    ax = axes[2, 0]
    zones(ax)
    line(ax, "mu_1_drive", "$\\mu$, pair entering at φ = 0", c="C0")
    line(ax, "mu_2_drive", "$\\mu$, pair ahead", c="C1")
    ax.axhline(0.0, c="0.4", lw=0.6)
    ax.set_ylabel("friction coefficient $\\mu$")
    ax.set_title("EHL friction, drive side (eq. 39–41)", fontsize=10)
    ax.legend(fontsize=8)

    ax = axes[2, 1]
    zones(ax)
    line(ax, "h_drive", "$h_d$ (drive side)", c="C0")
    line(ax, "h_back", "$h_k$ (back side)", c="C3")
    ax.set_ylabel("friction factor $h$")
    ax.legend(fontsize=8)

    ax = axes[3, 0]
    zones(ax)
    line(ax, "share_1_drive", "pair entering at φ = 0, $L_1$", c="C0")
    line(ax, "share_2_drive", "pair ahead, $L_2$", c="C1")
    ax.set_ylabel("load share")
    ax.set_xlabel("mesh phase φ (shaded: double-tooth zone)")
    ax.legend(fontsize=8)

    ax = axes[3, 1]
    zones(ax)
    for z in (0, 1):
        ax.plot(phase[z], cycle.tables.k_drive[z], c="k",
                label="$k_d$, drive side" if z == 0 else None)
        ax.plot(phase[z], cycle.tables.k_back[z], c="0.5", ls=":",
                label="$k_k$, back side" if z == 0 else None)
    ax.set_ylabel("dimensionless stiffness")
    ax.set_xlabel("mesh phase φ (shaded: double-tooth zone)")
    ax.legend(fontsize=8)


def plot_mesh_cycle(cycle, path=None):
    """The mesh parameters over one mesh cycle, in the manner of the paper's figures of
    stiffness and backlash along the line of action: (a) the elastic and comprehensive
    stiffness, on a linear axis, (b) the elastic parts of one tooth pair, (c) the thermal
    and oil-film stiffness in series with them, (d) the backlash, (e) friction, (f) the
    friction factors, (g) load sharing, (h) the dimensionless stiffness tables."""
    plt = _pyplot()
    v, phase = cycle.values, cycle.phase
    split = cycle.geometry.contact_ratio - 1.0
    fig, axes = plt.subplots(4, 2, figsize=(11.0, 13.0), sharex=True, constrained_layout=True)

    def zones(ax):
        ax.axvspan(0.0, split, color="0.93", lw=0)
        ax.axvline(split, c="0.5", lw=0.6)

    def line(ax, name, label, scale=1.0, **style):
        for z in (0, 1):  # zone by zone: a jump stays a jump
            ax.plot(phase[z], v[name][z] * scale, label=label if z == 0 else None, **style)

    ax = axes[0, 0]
    zones(ax)
    line(ax, "k_elastic_drive", "elastic $k_e$", scale=1e-8, c="C0")
    line(ax, "k_mesh_drive", "comprehensive $k_m$", scale=1e-8, c="k", lw=1.6)
    ax.set_ylabel("mesh stiffness ($10^8$ N/m)")
    ax.set_title("mesh stiffness, drive side (eq. 33–37)", fontsize=10)
    ax.legend(fontsize=8)

    ax = axes[0, 1]
    zones(ax)
    for name, c in (("bending", "C0"), ("shear", "C1"), ("axial", "C2"), ("fillet", "C4")):
        line(ax, f"k_{name}_1_drive", name, c=c)
    ax.axhline(cycle.hertz, c="C3", label="Hertzian")
    line(ax, "k_elastic_1_drive", "pair $k_e$", c="k", lw=1.8)
    ax.set_yscale("log")
    ax.set_ylabel("stiffness of one pair (N/m)")
    ax.set_title("elastic parts of the pair entering at φ = 0 (eq. 34)", fontsize=10)
    low, high = ax.get_ylim()
    ax.set_ylim(low, high * (high / low) ** 0.45)  # a band above the curves for the legend
    ax.legend(fontsize=8, ncol=3, loc="upper right")

    ax = axes[1, 0]
    zones(ax)
    line(ax, "k_thermal_drive", "temperature $k_t$", c="C3")
    line(ax, "k_oil_drive", "oil film $k_{oil}$", c="C2")
    ax.set_yscale("log")
    ax.set_ylabel("stiffness (N/m)")
    ax.set_title("in series with $k_e$: thermal and oil-film stiffness", fontsize=10)
    ax.legend(fontsize=8)

    _mesh_cycle_lower_panels(axes, cycle, zones, line)
    for ax, letter in zip(axes.ravel(), "abcdefgh"):
        _panel_letter(ax, letter)

    g = cycle.geometry
    fig.suptitle(f"mesh parameters: $z$ = {g.teeth[0]}/{g.teeth[1]}, $m$ = "
                 f"{cycle.pair.module_mm:g} mm, contact ratio $\\varepsilon_m$ = "
                 f"{g.contact_ratio:.6f}, "
                 f"$T_p$ = {cycle.pair.pinion_torque_nm:.4g} N·m, $k_{{av}}$ = "
                 f"{cycle.stiffness_scale:.4g} N/m", fontsize=11)
    return _saved(fig, path, 130)
