"""The paper's experiments as small data objects (seeded, documented).

A :class:`Scenario` says what the vehicle is asked to do and what happens to
it: the depth command and its shaping (:class:`~supercav_ctrl.reference.ReferenceSpec`),
a piecewise-constant payload schedule, an external disturbance, the duration
and the sampling of the recorded response.  The planing force is on in every
scenario.  Its exogenous signals are functions of time written once over a
math namespace (:meth:`Scenario.environment_signals`), so python-control and
the casadi engine see the same inputs.

Factories: :func:`step`, :func:`mass_change`, :func:`disturbance` and
:func:`beta_sweep` (paper Fig. 3, 7, 10 and 5).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..model.deprecation import renamed
from ..model.errors import InputError, check_choice, check_number
from ..model.fielddoc import Replaceable, document_fields
from ..model.ops import NUMPY
from ..model.params import VehicleParams
from .reference import ReferenceSpec

__all__ = [
    "Scenario",
    "BetaSweep",
    "SCENARIOS",
    "ENVIRONMENT_SIGNALS",
    "step",
    "mass_change",
    "disturbance",
    "beta_sweep",
    "make_scenario",
]

#: Output names of the environment block, in order.
ENVIRONMENT_SIGNALS = ("mass_change", "dist_force", "dist_moment")

#: Scenario names accepted by :func:`make_scenario` and the command line.
SCENARIOS = ("step", "mass_change", "disturbance")


@document_fields
@dataclasses.dataclass(frozen=True)
class Scenario(Replaceable):
    """One closed-loop experiment.

    The vehicle starts at the level-flight trim of its initial mass (depth 0)
    and is commanded ``reference.depth`` at t = 0.
    """

    name: str = "step"
    """Short identifier (used in file names and tables)."""
    reference: ReferenceSpec = ReferenceSpec()
    """Depth command and its shaping."""
    duration: float = 10.0
    """Simulated time [s]."""
    output_dt: float = 1e-3
    """Spacing of the recorded response [s] (the solver chooses its own steps)."""
    mass_schedule: tuple = ()
    """Payload changes ``((t_k, dm_k), ...)``: from t_k on, the mass is M + dm_k [kg]."""
    dist_start: float = 3.0
    """Time the external disturbance starts [s]."""
    dist_duration: float = math.inf
    """How long it lasts [s] (``inf``: to the end)."""
    dist_force: float = 0.0
    """Vertical disturbance force [N] (down positive)."""
    dist_moment: float = 0.0
    """Pitch disturbance moment [N m] (nose up positive)."""
    seed: int | None = None
    """Seed the random parts were drawn with (recorded, not used again)."""

    def __post_init__(self):
        if not isinstance(self.reference, ReferenceSpec):
            raise TypeError("Scenario.reference must be a ReferenceSpec")
        check_number("Scenario.duration", self.duration, 0, open_low=True, unit="s")
        check_number("Scenario.output_dt", self.output_dt, 0, self.duration / 10,
                     open_low=True, unit="s")
        # a tuple of (float, float) pairs however given, so that a scenario is hashable
        object.__setattr__(self, "mass_schedule",
                           tuple((float(t), float(dm)) for t, dm in self.mass_schedule))
        times = [t for t, _ in self.mass_schedule]
        if any(not (0 <= t < self.duration) for t in times) or times != sorted(times):
            raise InputError("Scenario.mass_schedule times must be increasing and within "
                             f"[0, duration); got {times}")
        if any(not math.isfinite(dm) for _, dm in self.mass_schedule):
            raise InputError("Scenario.mass_schedule payload changes must be finite")
        check_number("Scenario.dist_duration", self.dist_duration, 0, open_low=True, unit="s",
                     finite=False)
        for field in ("dist_start", "dist_force", "dist_moment"):
            check_number(f"Scenario.{field}", getattr(self, field))

    @property
    def timepts(self) -> np.ndarray:
        """Times at which the response is recorded [s]."""
        n = int(round(self.duration / self.output_dt))
        return np.linspace(0.0, n * self.output_dt, n + 1)

    @property
    def initial_mass_change(self) -> float:
        """Payload change in force at t = 0 [kg]."""
        return next((dm for t, dm in reversed(self.mass_schedule) if t <= 0.0), 0.0)

    @property
    def has_disturbance(self) -> bool:
        return self.dist_force != 0.0 or self.dist_moment != 0.0

    def undisturbed(self) -> Scenario | None:
        """The same scenario without its disturbance force -- the twin run disturbance
        attenuation is measured against -- or None if there is no force to attenuate."""
        if self.dist_force == 0.0:
            return None
        return self.replace(dist_force=0.0, dist_moment=0.0)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times at which an exogenous signal jumps (the engines restart there)."""
        pts = {t for t, _ in self.mass_schedule}
        if self.has_disturbance:  # an end at inf (held to the end) is past the duration
            pts.update((self.dist_start, self.dist_start + self.dist_duration))
        if self.reference.shape != "step":
            pts.add(self.reference.time)
        return tuple(sorted(t for t in pts if 0 < t < self.duration))

    def environment_signals(self, t, ops=NUMPY):
        """Values of :data:`ENVIRONMENT_SIGNALS` at time ``t`` (piecewise constant)."""
        dm = 0.0 * t
        previous = 0.0
        for tk, dmk in self.mass_schedule:
            dm = dm + ops.if_else(t >= tk, dmk - previous, 0.0)
            previous = dmk
        on = ops.if_else(t >= self.dist_start, 1.0, 0.0)
        if math.isfinite(self.dist_duration):
            on = on * ops.if_else(t < self.dist_start + self.dist_duration, 1.0, 0.0)
        return dm, self.dist_force * on, self.dist_moment * on

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["mass_schedule"] = [list(p) for p in self.mass_schedule]
        if math.isinf(self.dist_duration):
            d["dist_duration"] = "inf"
        return d


@document_fields(section="Attributes")
@dataclasses.dataclass(frozen=True)
class BetaSweep:
    """The step scenario for several fractional orders beta (paper Fig. 5)."""

    scenario: Scenario
    """The step scenario flown at every beta."""
    betas: tuple[float, ...]
    """The fractional orders beta [-], each in (0, 1)."""


# ----------------------------------------------------------------------------- factories
def step(*, depth: float = 3.0, shape: str = "step", time: float = 1.0,
         pitch: str = "level", duration: float = 10.0, **kwargs) -> Scenario:
    """3 m depth step from trim at t = 0, theta_d = 0 (paper Fig. 3).

    By default the raw step with a level pitch reference, as in the paper;
    ``shape``, ``time`` and ``pitch`` shape the reference instead
    (:class:`~supercav_ctrl.reference.ReferenceSpec`: e.g. ``shape="septic",
    time=1.0, pitch="flight-path"``).

    Parameters
    ----------
    depth : float
        Commanded depth change [m] (down positive; default 3).
    shape : {"step", "septic", "min-jerk"}
        The raw step (default, the paper's) or a reference shaped over ``time``.
    time : float
        Duration of a shaped reference [s] (default 1; ignored by ``"step"``).
    pitch : {"level", "flight-path"}
        theta_ref = 0 (default, the paper's) or along the reference flight path.
    duration : float
        Simulated time [s] (default 10).
    **kwargs
        Other :class:`Scenario` fields (``name``, ``output_dt``, ``mass_schedule``,
        ``dist_force``, ...).

    Returns
    -------
    Scenario
        Named ``"step"`` unless ``name`` is given.

    Raises
    ------
    ValueError
        For a bad reference or scenario field (the message names it).

    Examples
    --------
    >>> s = step(shape="septic", time=1.0, pitch="flight-path")
    >>> s.reference.depth, s.duration
    (3.0, 10.0)
    """
    ref = ReferenceSpec(depth=depth, shape=shape, time=time, pitch=pitch)
    return Scenario(name=kwargs.pop("name", "step"), reference=ref, duration=duration, **kwargs)


@renamed(params="vehicle")
def mass_change(seed: int = 0, *, small: float = 0.05, large: float = 0.25,
                interval: float = 0.5, vehicle: VehicleParams | None = None,
                **kwargs) -> Scenario:
    """The step plus random payload changes around the nominal mass (paper Fig. 7b).

    The payload is redrawn every ``interval`` s from ``t = interval`` on, uniformly
    within +-``small`` of the nominal mass around a level that jumps twice: at
    t = 5 s to +-``large`` of the nominal mass and at t = 7 s to the opposite
    sign (each jump scaled by a factor drawn uniformly from [0.8, 1], with a
    random common sign).  ``seed`` selects the draw (numpy ``default_rng``).
    The fractions are of ``vehicle.mass``, the nominal mass of the vehicle
    flown (``vehicle`` default: the paper's vehicle, ``VehicleParams()``).

    Parameters
    ----------
    seed : int
        Seed of the draw (default 0); recorded as ``Scenario.seed``.
    small : float
        Half-width of the redrawn payload, a fraction of the nominal mass [-] in [0, 1)
        (default 0.05).
    large : float
        Size of the level from t = 5 s and of the opposite one from t = 7 s, a fraction
        of the nominal mass [-] in [0, 1) (default 0.25).
    interval : float
        Time between redraws [s] (default 0.5).
    vehicle : VehicleParams, optional
        The vehicle flown, whose nominal mass the fractions are of.
    **kwargs
        ``depth``, ``shape``, ``time``, ``pitch``, ``duration`` as in :func:`step`, and
        other :class:`Scenario` fields.

    Returns
    -------
    Scenario
        Named ``"mass_change"``; ``mass_schedule`` holds ``(t [s], payload [kg])``.

    Raises
    ------
    ValueError
        For a ``seed`` that is not an integer >= 0, ``small`` or ``large`` outside
        [0, 1), or ``interval`` <= 0.

    Examples
    --------
    >>> s = mass_change(seed=1)
    >>> s.mass_schedule[0][0], len(s.mass_schedule)
    (0.5, 19)
    """
    mass = (vehicle if vehicle is not None else VehicleParams()).mass
    check_number("mass_change: seed", seed, 0, integer=True, strict=True)
    check_number("mass_change: small", small, 0, 1, open_high=True)  # fractions of the mass
    check_number("mass_change: large", large, 0, 1, open_high=True)
    check_number("mass_change: interval", interval, 0, open_low=True, unit="s", finite=False)
    base = step(**{k: kwargs.pop(k) for k in list(kwargs)
                   if k in ("depth", "shape", "time", "pitch", "duration")})
    rng = np.random.default_rng(seed)
    sign = 1.0 if rng.random() < 0.5 else -1.0
    level5 = sign * large * rng.uniform(0.8, 1.0)
    level7 = -sign * large * rng.uniform(0.8, 1.0)
    times = {round(k * interval, 12) for k in range(1, int(math.floor(base.duration / interval
                                                                         + 1e-9)))}
    times |= {t for t in (5.0, 7.0) if t < base.duration}
    schedule = []
    for t in sorted(times):
        level = level7 if t >= 7.0 else level5 if t >= 5.0 else 0.0
        schedule.append((t, float((level + rng.uniform(-small, small)) * mass)))
    return base.replace(name="mass_change", mass_schedule=tuple(schedule), seed=seed, **kwargs)


def disturbance(force: float = 200.0, *, moment: float = 0.0, start: float = 3.0,
                hold: float = math.inf, **kwargs) -> Scenario:
    """The step plus an external disturbance from t = 3 s (paper Fig. 10).

    A vertical force ``force`` [N] (default 200 N, about the vehicle's weight)
    and a pitch moment ``moment`` [N m] switched on at ``start`` and held for
    ``hold`` s (default: to the end).

    Parameters
    ----------
    force : float
        Vertical disturbance force [N] (down positive; default 200).
    moment : float
        Pitch disturbance moment [N m] (nose up positive; default 0).
    start : float
        Time the disturbance is switched on [s] (default 3).
    hold : float
        How long it is held [s] (default ``inf``: to the end of the scenario); the
        scenario's ``dist_duration``.
    **kwargs
        ``depth``, ``shape``, ``time``, ``pitch``, ``duration`` (the scenario's length,
        default 10 s) as in :func:`step`, and other :class:`Scenario` fields.

    Returns
    -------
    Scenario
        Named ``"disturbance"``; :meth:`Scenario.undisturbed` is its twin without the
        force (for the disturbance attenuation).

    Examples
    --------
    >>> s = disturbance(100.0, duration=5.0)
    >>> s.dist_force, s.dist_start, s.duration
    (100.0, 3.0, 5.0)
    """
    return step(name="disturbance", dist_force=float(force), dist_moment=float(moment),
                dist_start=float(start), dist_duration=float(hold), **kwargs)


def beta_sweep(betas=(0.01, 0.05, 0.1, 0.2, 0.3), **kwargs) -> BetaSweep:
    """The step scenario for several fractional orders beta (paper Fig. 5).

    Parameters
    ----------
    betas : sequence of float
        Fractional orders beta of the AFOSMC [-], each in (0, 1) (default: the paper's
        0.01, 0.05, 0.1, 0.2, 0.3).
    **kwargs
        Arguments of :func:`step` (``depth``, ``shape``, ``duration``, ...).

    Returns
    -------
    BetaSweep
        ``scenario`` (the step) and ``betas``.

    Raises
    ------
    ValueError
        For no beta, or one outside (0, 1).
    """
    betas = tuple(float(b) for b in betas)
    if not betas or any(not 0 < b < 1 for b in betas):
        raise InputError(f"beta_sweep: betas = {betas!r} must be non-empty, each in (0, 1)")
    return BetaSweep(scenario=step(**kwargs), betas=betas)


@renamed(params="vehicle")
def make_scenario(name: str, *, seed: int = 0, disturbance_size: float | None = None,
                  vehicle: VehicleParams | None = None, **kwargs) -> Scenario:
    """Scenario by name (``"step"``, ``"mass_change"``, ``"disturbance"``).

    Parameters
    ----------
    name : {"step", "mass_change", "disturbance"}
        The factory: :func:`step`, :func:`mass_change` or :func:`disturbance`.
    seed : int
        Seed of the payload changes of ``"mass_change"`` (default 0).
    disturbance_size : float, optional
        Force of ``"disturbance"`` [N] (default 200).
    vehicle : VehicleParams, optional
        The vehicle flown: the payload changes of ``"mass_change"`` are fractions of
        ``params.mass``.
    **kwargs
        Arguments of the factory (``shape``, ``time``, ``pitch``, ``duration`` -- the
        scenario's length -- ...).

    Returns
    -------
    Scenario

    Raises
    ------
    ValueError
        For an unknown name or a bad argument (the message names it).
    """
    check_choice("scenario", name, SCENARIOS)
    if name == "step":
        return step(**kwargs)
    if name == "mass_change":
        return mass_change(seed, vehicle=vehicle, **kwargs)
    return disturbance(200.0 if disturbance_size is None else disturbance_size, **kwargs)
