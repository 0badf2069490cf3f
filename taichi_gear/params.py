"""Parameters of the five-state model, of the numerics, and their validation.

Everything a run depends on is in frozen dataclasses:

* :class:`ModelParams`: the dimensionless model of MODEL.md §2 (ω, F, ε, ζ, ε_m, Ds, Dd),
  the stiffness ratio of the ``piecewise`` preset (MODEL.md §8), the model variant
  (``five-state``, ``traditional`` of MODEL.md §7, or ``published``), its two switches
  (the backlash's form and the damping while the teeth are apart) and the preset name;
* :class:`Numerics`: step grid, transient and recorded mesh periods, initial state, section
  buffers, classification tolerances;
* :class:`InitialConditions`: the initial states a map starts each point from.

Invalid values raise :class:`ParameterError`, whose message names the field and the value.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from taichi_gear.conventions import mesh_period
from taichi_gear.errors import UserError
from taichi_gear.wording import big_number

#: Contact ratio of the paper's gear pair (MODEL.md §1, Table 1).
CONTACT_RATIO = 1.594988
#: Meshing damping ratio ζ (MODEL.md §2, eq. 38).
DAMPING_RATIO = 0.07
#: Dimensionless half-backlash in the single- and double-tooth zones (MODEL.md §2).
HALF_BACKLASH_SINGLE = 0.89
HALF_BACKLASH_DOUBLE = 0.79
#: k_double / k_single of the ``piecewise`` preset (MODEL.md §8).
STIFFNESS_RATIO = 1.5

MODELS = ("five-state", "traditional", "published")
#: The backlash: D(φ) of the preset (time-varying), or one constant value b.
BACKLASHES = ("time-varying", "constant")
#: The damping: in contact only, 2ζ√k(φ)·x′ (off, MODEL.md eq. 38), or 2ζ√k̄·x′ at all
#: times, also while the teeth are apart (on, as in MODEL.md §7; k̄ = 1 in the tables).
FREE_DAMPINGS = ("off", "on")
#: Each model's switches (backlash, free damping) and tables (preset), where a run does
#: not set them. The traditional model also has the stiffness of MODEL.md §7 (the drive
#: side's on both sides, no friction), which differs from the five-state model's only on
#: the ``paper`` tables. ``published``: the combination that reproduces the paper's
#: ω-sweep codes best (docs/PAPER.md, "Which model the paper ran"): the ``paper`` tables
#: (stiffness, friction, both sides) with a constant backlash and the damping always on.
MODEL_SWITCHES = {"five-state": ("time-varying", "off", "piecewise"),
                  "traditional": ("constant", "on", "piecewise"),
                  "published": ("constant", "on", "paper")}
SWITCHES = ("backlash", "free_damping", "preset")
PRESETS = ("piecewise", "paper")
COUNTINGS = ("sections", "events")
#: The integrators: ``exact`` (closed-form pieces, MODEL.md §11, where the tables are
#: constant in each zone with h = 1), ``rk4`` (event-located RK4 on any tables), ``auto``
#: (exact where it applies, else rk4).
INTEGRATORS = ("auto", "exact", "rk4")
#: Grid steps per mesh period of the exact integrator, whatever steps_per_period says. Its
#: error does not depend on them: they set how often its enclosure test runs (a history
#: holds engine.located.HISTORY_SAMPLES samples a step). Its kernel ran a 64×64 point set
#: in 0.83–0.90 of the time at 12–16 steps as at 32, and in 1.1 at 8 (PERFORMANCE.md);
#: at 16 a step is at most a third of the contact's period for ω ≥ 0.2.
EXACT_STEPS = 16

#: The automatic rule for the steps per mesh period: the smallest S of the ladder
#: 256, 384, 512, 768, 1024, 1536, ... (256·2^k and 384·2^k) with T/S ≤ AUTO_MAX_DT.
#: A ladder rather than a smooth function of ω, so that a sweep or map needs only a few
#: distinct step grids and every point runs with the very S a single trajectory at its ω
#: would use. AUTO_MAX_DT keeps the strobe points within 1e-6 of a tight reference
#: integrator for ω in [0.1, 3] (tests/analysis/test_reference_agreement.py).
AUTO_MIN_STEPS = 256
#: Largest steps per period and mesh periods per run (the kernel counts them in int32).
MAX_STEPS = 2**20
MAX_PERIODS = 2**30
AUTO_MAX_DT = 0.05
#: The box (x_min, x_max, v_min, v_max) of a map's initial conditions.
IC_BOX = (-1.5, 1.5, -1.5, 1.5)


class ParameterError(ValueError, UserError):
    """An invalid parameter value; the message names the field and the value."""


def _check_finite(name: str, value: float) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")


@dataclass(frozen=True)
class ModelParams:
    """Dimensionless parameters of the gear-pair model (MODEL.md §2, §7, §8).

    Attributes:
        omega: meshing frequency ω = ω_h/ω_n (> 0); mesh period T = 2π/ω.
        F: dimensionless load F (mean torque factor).
        eps: transmission-error coefficient ε; the excitation is ε ω² cos(ω t).
        zeta: meshing damping ratio ζ; contact damping ξ = 2 ζ sqrt(k) (eq. 38).
        eps_m: contact ratio ε_m (1 < ε_m < 2); double-tooth zone is 0 ≤ φ < ε_m − 1.
        Ds: half-backlash in the single-tooth zone.
        Dd: half-backlash in the double-tooth zone (0 ≤ Dd ≤ Ds).
        stiffness_ratio: k_double/k_single of the ``piecewise`` preset (mean stiffness 1).
        model: ``five-state`` (MODEL.md §2), ``traditional`` (MODEL.md §7) or
            ``published`` (MODEL_SWITCHES).
        backlash: ``time-varying`` (the preset's D(φ)) or ``constant`` (one half-backlash
            b at every phase); None: the model's (MODEL_SWITCHES).
        backlash_value: b of a constant backlash; None means the phase average of the
            preset's D(φ), (ε_m − 1)·Dd + (2 − ε_m)·Ds ≈ 0.8305 for ``piecewise``
            (MODEL.md §7).
        free_damping: ``off`` (damping 2ζ√k(φ)·x′ in contact only, eq. 38) or ``on``
            (2ζ√k̄·x′ at all times in its place, also while the teeth are apart, as in
            MODEL.md §7); None: the model's (MODEL_SWITCHES).
        preset: mesh-phase tables: ``piecewise`` (MODEL.md §8, friction off) or ``paper``
            (computed from the paper's gear pair by :mod:`taichi_gear.mesh`; its zones follow
            the computed contact ratio, and eps_m and stiffness_ratio do not apply); None:
            the model's (MODEL_SWITCHES).
    """

    omega: float
    F: float
    eps: float
    zeta: float = DAMPING_RATIO
    eps_m: float = CONTACT_RATIO
    Ds: float = HALF_BACKLASH_SINGLE
    Dd: float = HALF_BACKLASH_DOUBLE
    stiffness_ratio: float = STIFFNESS_RATIO
    model: str = "five-state"
    backlash: str | None = None
    backlash_value: float | None = None
    free_damping: str | None = None
    preset: str | None = None

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ParameterError(f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        # the switches a run leaves out are its model's (stored resolved: a file says
        # what ran, and two runs of one model compare equal whichever way it was named)
        for name, choices, default in zip(SWITCHES, (BACKLASHES, FREE_DAMPINGS, PRESETS),
                                          MODEL_SWITCHES[self.model]):
            value = getattr(self, name)
            if value is None:
                object.__setattr__(self, name, default)
            elif value not in choices:
                raise ParameterError(f"{name.replace('_', '-')} must be one of "
                                     f"{', '.join(choices)}, got {value!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("model", "preset", "backlash", "free_damping") or (
                    f.name == "backlash_value" and value is None):
                continue
            _check_finite(f.name, value)
        if self.omega <= 0:
            raise ParameterError(f"omega must be > 0, got {self.omega!r}")
        if self.zeta < 0:
            raise ParameterError(f"zeta must be >= 0, got {self.zeta!r}")
        if not 1.0 < self.eps_m < 2.0:
            raise ParameterError(f"eps_m must lie in (1, 2), got {self.eps_m!r}")
        if self.Dd < 0:
            raise ParameterError(f"Dd must be >= 0, got {self.Dd!r}")
        if self.Ds < self.Dd:
            raise ParameterError(f"Ds must be >= Dd = {self.Dd!r}, got Ds = {self.Ds!r}")
        if self.stiffness_ratio <= 0:
            raise ParameterError(f"stiffness_ratio must be > 0, got {self.stiffness_ratio!r}")
        if self.backlash_value is not None and self.backlash_value < 0:
            raise ParameterError(f"backlash_value must be >= 0, got {self.backlash_value!r}")
        if self.backlash_value is not None and not self.constant_backlash:
            raise ParameterError(
                f"backlash_value = {self.backlash_value!r} needs a constant backlash, and "
                f"the {self.model} model's is {self.backlash} (set backlash to constant)")

    @property
    def period(self) -> float:
        """Mesh period T = 2π/ω in dimensionless time."""
        return mesh_period(self.omega)

    @property
    def constant_backlash(self) -> bool:
        return self.backlash == "constant"

    def label(self) -> str:
        """The model and its tables in words, with any switch that differs from the
        model's own: "five-state (constant backlash, free damping on), paper"."""
        own = dict(zip(SWITCHES, MODEL_SWITCHES[self.model]))
        changed = []
        if self.backlash != own["backlash"] or self.backlash_value is not None:
            value = "" if self.backlash_value is None else f" b = {self.backlash_value:g}"
            changed.append(f"{self.backlash} backlash{value}")
        if self.free_damping != own["free_damping"]:
            changed.append(f"free damping {self.free_damping}")
        return self.model + (f" ({', '.join(changed)})" if changed else "") + f", {self.preset}"

    def replace(self, **changes) -> ModelParams:
        """A copy with ``changes``; a new model brings its own switches, except those the
        changes set or that differ from this model's own (set on purpose)."""
        values = {**asdict(self), **changes}
        if changes.get("model", self.model) != self.model:
            for name, own in zip(SWITCHES, MODEL_SWITCHES[self.model]):
                if name not in changes and values[name] == own:
                    values[name] = None
        return ModelParams(**values)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Numerics:
    """Numerical settings of a run.

    Attributes:
        steps_per_period: RK4 steps per mesh period S (≥ 8), or None for the automatic rule:
            the smallest of 256, 384, 512, 768, 1024, ... with time step T/S ≤ 0.05.
        transient: mesh periods integrated and discarded before recording.
        record: mesh periods recorded (strobe points, section crossings); ≥ 2·n_max.
        x0, v0: initial state at t = 0 (x0 = 1 sits near the static drive-side equilibrium).
        n_max: largest period, in mesh periods, that classification looks for.
        period_tol: two strobe points n periods apart "repeat" when they differ by less
            than this in both x and v.
        chaos_threshold: an aperiodic response is ``chaos`` when its top Lyapunov exponent
            exceeds this (per unit dimensionless time).
        lyapunov: compute the top Lyapunov exponent (tangent dynamics with saltation).
        counting: ``sections`` (MODEL.md §5, default) or ``events`` (MODEL.md §5.1).
        max_hits: capacity of each section's crossing buffer per point; counts stay exact
            when a buffer fills.
        history_periods: mesh periods of x, v, F_m, state kept at every step at the end of
            the run (trajectory inspection only; a shorter run keeps all of its periods).
        divergence_limit: |x| or |v| above this marks the point diverged.
        phase0: the mesh phase in [0, 1) at which a run starts from (x0, v0); its strobe
            points lie in the section t = phase0·T mod T (maps, basins, sweeps and orbits;
            a trajectory's times assume 0).
        integrator: ``auto`` (exact where the tables are constant in each zone with h = 1:
            the piecewise preset with any model switch; else rk4), ``exact`` (closed-form
            pieces, MODEL.md §11: no step error, steps_per_period does not apply) or
            ``rk4`` (event-located RK4 at steps_per_period). The jobs put the one that runs
            in place of ``auto`` (planning.with_integrator), so results and files name it.
    """

    steps_per_period: int | None = None
    transient: int = 500
    record: int = 100
    x0: float = 1.0
    v0: float = 0.0
    n_max: int = 32
    period_tol: float = 1e-6
    chaos_threshold: float = 1e-3
    lyapunov: bool = True
    counting: str = "sections"
    max_hits: int = 4096
    history_periods: int = 64
    divergence_limit: float = 1e6
    phase0: float = 0.0
    integrator: str = "auto"

    def __post_init__(self) -> None:
        for name in ("transient", "record", "n_max", "max_hits", "history_periods"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool):
                raise ParameterError(f"{name} must be an integer, got {value!r}")
        if self.steps_per_period is not None:
            s = self.steps_per_period
            if not isinstance(s, int) or isinstance(s, bool):
                raise ParameterError(f"steps_per_period must be an integer, got {s!r}")
            if s < 8:
                raise ParameterError(f"steps_per_period must be >= 8, got {s!r}")
            if s > MAX_STEPS:
                raise ParameterError(f"steps_per_period must be <= {MAX_STEPS}, got {s!r}")
        for name in ("x0", "v0", "period_tol", "chaos_threshold", "divergence_limit",
                     "phase0"):
            _check_finite(name, getattr(self, name))
        if not 0.0 <= self.phase0 < 1.0:
            raise ParameterError(f"phase0 must be in [0, 1), got {self.phase0!r}")
        if self.transient < 0:
            raise ParameterError(f"transient must be >= 0, got {self.transient!r}")
        if self.transient + self.record > MAX_PERIODS:
            raise ParameterError(f"transient + record must be <= {MAX_PERIODS} mesh periods, "
                                 f"got {self.transient + self.record!r}")
        if self.n_max < 1:
            raise ParameterError(f"n_max must be >= 1, got {self.n_max!r}")
        if self.record < 2 * self.n_max:
            raise ParameterError(
                f"record must be >= 2*n_max = {2 * self.n_max} periods, got {self.record!r}"
            )
        if self.period_tol <= 0:
            raise ParameterError(f"period_tol must be > 0, got {self.period_tol!r}")
        if self.max_hits < 1:
            raise ParameterError(f"max_hits must be >= 1, got {self.max_hits!r}")
        if self.history_periods < 0:
            raise ParameterError(f"history_periods must be >= 0, got {self.history_periods!r}")
        if self.divergence_limit <= 0:
            raise ParameterError(
                f"divergence_limit must be > 0, got {self.divergence_limit!r}"
            )
        if self.integrator not in INTEGRATORS:
            raise ParameterError(
                f"integrator must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}"
            )
        if self.counting not in COUNTINGS:
            raise ParameterError(
                f"counting must be one of {', '.join(COUNTINGS)}, got {self.counting!r}"
            )

    def steps_for(self, omega: float) -> int:
        """Steps per mesh period at meshing frequency omega (see AUTO_MAX_DT); at most
        MAX_STEPS, as for an explicit steps_per_period: a slower mesh is refused."""
        if self.steps_per_period is not None:
            return self.steps_per_period
        needed = 2.0 * math.pi / (omega * AUTO_MAX_DT)
        if needed > MAX_STEPS:
            periods = self.transient + self.record
            raise ParameterError(
                f"omega={omega:g} needs {big_number(needed)} RK4 steps per mesh period for a time "
                f"step <= {AUTO_MAX_DT} (at most {MAX_STEPS:,}): {periods} mesh periods would "
                f"take {needed * periods:.2g} steps per point; give omega >= "
                f"{2.0 * math.pi / (MAX_STEPS * AUTO_MAX_DT):.3g}")
        steps = AUTO_MIN_STEPS
        while steps < needed:  # 256, 384, 512, 768, ...
            steps = steps * 3 // 2 if steps & (steps - 1) == 0 else steps * 4 // 3
        return steps

    def integrator_words(self, short: bool = False) -> str:
        """The integrator in words, for a figure's title: the exact one's closed form, or
        RK4 and its steps per period (``short``: S and its number only)."""
        if self.integrator == "exact":
            return "exact integrator (closed form)"
        name = "" if self.integrator == "rk4" else f"integrator {self.integrator}, "
        if short:
            return f"{name}RK4, S {self.steps_per_period or 'auto'}"
        return name + (f"{self.steps_per_period} RK4 steps a period" if self.steps_per_period
                       else "S auto (RK4 steps a period: the fewest of 256, 384, … with a "
                            "step ≤ 0.05)")

    def replace(self, **changes) -> Numerics:
        return Numerics(**{**asdict(self), **changes})

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class InitialConditions:
    """K initial states per point: a grid (``random=False``) or a seeded uniform sample over
    the box (x_min, x_max, v_min, v_max). K = 1 means just (x0, v0) of the numerics."""

    count: int = 1
    box: tuple = IC_BOX
    random: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.count, int) or self.count < 1:
            raise ParameterError(f"ics must be a whole number >= 1, got {self.count!r}")
        if not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise ParameterError(f"seed must be an integer in [0, 2**63), got {self.seed!r}")
        x_lo, x_hi, v_lo, v_hi = self.box
        if not (np.isfinite(self.box).all() and x_lo < x_hi and v_lo < v_hi):
            raise ParameterError(f"ics box must be xmin<xmax, vmin<vmax, got {self.box!r}")

    def states(self, numerics: Numerics) -> np.ndarray:
        """(K, 2) initial (x0, v0)."""
        if self.count == 1:
            return np.array([[numerics.x0, numerics.v0]])
        x_lo, x_hi, v_lo, v_hi = self.box
        if self.random:
            rng = np.random.default_rng(self.seed)
            return np.column_stack([rng.uniform(x_lo, x_hi, self.count),
                                    rng.uniform(v_lo, v_hi, self.count)])
        nx = int(np.ceil(np.sqrt(self.count)))
        ny = int(np.ceil(self.count / nx))
        gx, gv = np.meshgrid(np.linspace(x_lo, x_hi, nx), np.linspace(v_lo, v_hi, ny))
        return np.column_stack([gx.ravel(), gv.ravel()])[: self.count]


def split_options(options: dict, numerics: Numerics | None = None) -> tuple[dict, Numerics]:
    """Keyword options of the Python API split into ModelParams fields (returned as a dict)
    and Numerics fields (applied to ``numerics``, default Numerics()); any other name is a
    ParameterError."""
    model_keys = {f.name for f in fields(ModelParams)}
    num_keys = {f.name for f in fields(Numerics)}
    unknown = set(options) - model_keys - num_keys
    if unknown:
        raise ParameterError(f"unknown option(s): {', '.join(sorted(unknown))}")
    numerics = (numerics or Numerics()).replace(
        **{k: v for k, v in options.items() if k in num_keys})
    return {k: v for k, v in options.items() if k in model_keys}, numerics
