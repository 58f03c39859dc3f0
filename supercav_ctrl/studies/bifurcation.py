"""Bifurcation analysis of the state-feedback loop against the vehicle mass (paper Fig. 2).

The paper flies the vehicle under linear state feedback, changes its mass and
reports bifurcations of the heave velocity ``w`` near the nominal 23 kg, with a
stable range at 25-27 kg.  This module repeats that study on our model:

* :func:`bifurcation` -- the brute-force diagram.  For each total mass, the
  controlled vehicle (designed once for the *nominal* vehicle, not retuned) is
  simulated from several seeded initial conditions long enough to pass the
  transient; the motion after it is classified (:func:`classify_motion`) and the
  local extrema of ``w`` and the period are recorded.  Periodic motions are
  located precisely by shooting (:func:`~.invariant_sets.periodic_orbit`) and their Floquet
  multipliers reported; the closed-loop equilibrium is found by a root solve
  and its eigenvalues reported (:func:`find_equilibrium`).  Because brute
  force only ever sees attractors, the edge of the basin of attraction is
  also tracked (:func:`track_edge`) and the periodic orbit on it -- an
  unstable tail-slap cycle, in this model -- located and continued in mass.
* The generic tools -- :class:`~.dynamics.Flow`, :func:`~.dynamics.simulate_flow`,
  :func:`~.dynamics.classify_motion` in :mod:`.dynamics`;
  :func:`~.invariant_sets.find_equilibrium`, :func:`~.invariant_sets.periodic_orbit`,
  :func:`~.invariant_sets.track_edge` in :mod:`.invariant_sets` -- are tested on
  systems with known answers.

The closed loop is the toolbox's one loop: :func:`~supercav_ctrl.closed_loop`
of the state feedback and the plant, compiled by the engine
(:func:`~supercav_ctrl.engine.compile_system`) with the reference held at
depth 0 and the payload as the flow's parameter.  The compiled right-hand
side serves cvodes, the Jacobians and the shooting's sensitivities, and is
called numerically by scipy's integrators (the cross-checks).

States of the closed loop (the plant's): ``z`` [m], ``w`` [m/s], ``theta`` [rad],
``q`` [rad/s]; parameter: ``mass_change`` [kg] = total mass - nominal mass.
``docs/bifurcation.md`` gives the measured diagram and what it means.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time

import numpy as np

from ..controllers.common import ActuatorLimits, SettingsMixin, with_overrides
from ..controllers.state_feedback import (
    STATE_FEEDBACK_GAIN_SETS,
    StateFeedbackSettings,
    state_feedback,
)
from ..engine.compiler import compile_system
from ..loop.assembly import closed_loop
from ..model.deprecation import renamed
from ..model.domain import DivergenceBounds
from ..model.errors import InputError, check_choice, check_number
from ..model.fielddoc import document_fields
from ..model.ops import NUMPY
from ..model.params import VehicleParams
from ..model.vehicle import STATES, planing_velocity, supercav_plant
from ..runs.batch import executor_of, local_mode, run_batch
from ..runs.columns import table
from .dynamics import (
    FLOW_INTEGRATORS,
    MOTION_KINDS,
    Flow,
    classify_motion,
    cluster,
    local_extrema,
    simulate_flow,
)
from .invariant_sets import (
    Equilibrium,
    find_equilibrium,
    orbit_from_edge,
    orbit_samples,
    track_edge,
    try_periodic_orbit,
)

__all__ = [
    "BIFURCATION_GAIN_SETS",
    "EQUILIBRIA_TABLE",
    "EXTREMA_TABLE",
    "MOTION_KINDS",
    "ORBITS_TABLE",
    "RUNS_TABLE",
    "BifurcationSettings",
    "BifurcationResult",
    "bifurcation",
    "closed_loop_flow",
    "parse_mass_range",
]

#: Gain sets of the study: the two of :data:`STATE_FEEDBACK_GAIN_SETS` (LQR
#: with Bryson weights at the nominal trim) and ``"weak"``, added here because
#: the two given sets show no bifurcation at all in 15-35 kg (docs/bifurcation.md):
#: ten to a hundred times larger acceptable excursions (z 10 m, w 10 m/s,
#: theta 1 rad, q 10 rad/s; deflections 0.1 rad), so low gains that a mass
#: change pushes the equilibrium towards the planing onset.  It illustrates
#: what a bifurcation of this model looks like; it is not a design to fly.
BIFURCATION_GAIN_SETS = {
    **STATE_FEEDBACK_GAIN_SETS,
    "weak": StateFeedbackSettings(z_scale=10.0, w_scale=10.0, theta_scale=1.0, q_scale=10.0),
}


def _domain_stop(bounds: DivergenceBounds):
    """``bounds`` (depth command 0) as the vectorized ``stop`` of :func:`simulate_flow`."""
    return lambda t, x: 1.0 - bounds.ratio(x, 0.0, NUMPY)


@renamed(params="vehicle", limits="delta_max")
def closed_loop_flow(vehicle: VehicleParams | None = None, *, gain_set: str = "default",
                     settings: StateFeedbackSettings | None = None, gain=None,
                     delta_max="default", variant: str = "dk", planing: bool = True) -> Flow:
    """The vehicle under the nominal state feedback, holding depth 0, as a :class:`Flow`.

    The loop is :func:`~supercav_ctrl.closed_loop` of the state feedback and
    the plant, compiled by the engine, with the reference held at depth 0 and
    the flow's parameter ``p = [dm]`` the payload change [kg].  The gain K is
    the LQR gain of ``settings`` (or of ``BIFURCATION_GAIN_SETS[gain_set]``) at
    the *nominal* trim, or ``gain``; the feedforward is the nominal trim.
    Neither is retuned for the mass: that is the perturbation the study examines.

    Parameters
    ----------
    delta_max : "default", None, float, pair or ActuatorLimits
        ``"default"``: the settings' limits (+-0.35 rad, pitch-priority
        allocation); None: unlimited deflections.

    Returns
    -------
    Flow
        States: the loop's (the plant's ``z, w, theta, q``).  Attributes
        ``gain`` (K, 2 x 4), ``settings``, ``delta_max``, ``delta_trim``,
        ``vehicle``, ``variant``, ``planing``, ``loop`` and ``deflections(x)``.
    """
    import casadi as ca

    vehicle = vehicle or VehicleParams()  # a vehicle of another type: state_feedback's TypeError
    if settings is not None and not isinstance(settings, StateFeedbackSettings):
        raise TypeError("settings must be a StateFeedbackSettings")
    s = settings or BIFURCATION_GAIN_SETS[check_choice("gain_set", gain_set, BIFURCATION_GAIN_SETS)]
    lim = s.delta_max if isinstance(delta_max, str) and delta_max == "default" else \
        ActuatorLimits.coerce(delta_max)
    ctrl = state_feedback(vehicle, variant=variant, settings=s.replace(delta_max=lim), gain=gain)
    # the loop's actuators take the controller's limits, lim
    loop = closed_loop(ctrl, supercav_plant(vehicle, variant=variant, planing=planing))
    compiled = compile_system(loop)
    p0 = compiled.pack(loop)
    x = ca.SX.sym("x", compiled.nx)
    dm = ca.SX.sym("dm")
    r = ca.vertcat(*[dm if (kind == "environment" and name == "mass_change") else 0.0
                     for _path, kind, labels in compiled.exogenous  # hold depth 0; payload dm
                     for name in labels])
    f = ca.Function("closed_loop_flow", [x, dm], [compiled.update(0.0, x, r, p0)])
    y = compiled.output(0.0, x, r, p0)
    rows = compiled.output_labels
    g = ca.Function("deflections", [x, dm],
                    [ca.vertcat(y[rows.index("delta_e")], y[rows.index("delta_c")])])
    flow = Flow.from_casadi(f, state_names=tuple(loop.state_labels))
    flow.gain, flow.settings, flow.delta_max = ctrl.gain, s, lim
    flow.delta_trim = (ctrl.trim.delta_e, ctrl.trim.delta_c)
    flow.vehicle, flow.variant, flow.planing, flow.loop = vehicle, variant, planing, loop
    flow.deflections = lambda x, dm=0.0: tuple(
        float(v) for v in np.array(g(np.asarray(x, float), dm)).ravel())
    return flow


#: Most initial conditions per mass.
MAX_SEEDS = 1000
#: Most masses one study takes (each is ``seeds`` runs, an equilibrium and an edge search).
MAX_MASSES = 2000


@document_fields
@dataclasses.dataclass(frozen=True)
class BifurcationSettings(SettingsMixin):
    """Numerics and initial conditions of :func:`bifurcation` (recorded with the result)."""

    duration: float = 40.0
    """Simulated time per run [s]."""
    transient: float = 30.0
    """Time discarded before the motion is classified [s]."""
    seeds: int = 8
    """Initial conditions per mass: the level-flight trim, then ``seeds - 1`` random draws."""
    seed: int = 0
    """Seed of the draws (numpy's PCG64 generator); the same draws at every mass."""
    ic_box: tuple = (0.5, 2.5, 0.02, 1.0)
    """Half-widths of the uniform draws of (z [m], w [m/s], theta [rad], q [rad/s]) about
    level flight at depth 0; w beyond the planing onset (1.64 m/s) so that some runs start
    with the tail planing."""
    output_dt: float = 1e-3
    """Sampling of the simulated response [s]."""
    integrator: str = "cvodes"
    """Integrator: casadi's cvodes, or a ``solve_ivp`` method (as listed in
    ``FLOW_INTEGRATORS``)."""
    rtol: float = 1e-8
    """Relative tolerance of the integrator [-]."""
    atol: float = 1e-10
    """Absolute tolerance of the integrator [each state's unit: m, m/s, rad, rad/s]."""
    eq_tol: float = 1e-5
    """Peak-to-peak of w [m/s] below which the motion is an equilibrium."""
    rel_tol: float = 1e-3
    """Relative repetition tolerance of the periodicity test [-]."""
    shooting: bool = True
    """Locate periodic motions by shooting and report their Floquet multipliers."""
    shooting_tol: float = 1e-8
    """Convergence tolerance of the shooting [-] (relative to the state; see
    :func:`~.invariant_sets.periodic_orbit`)."""
    bounds: DivergenceBounds = dataclasses.field(default_factory=DivergenceBounds)
    """Domain of validity; leaving it ends a run as ``"diverged"``."""
    edge_tracking: bool = True
    """Look for the periodic orbit on the edge of the basin of attraction (unstable, so
    invisible to brute force): bisect the initial heave velocity w0 (from level flight)
    between recovery and divergence, then shoot from the oscillation the edge run lingers in;
    at the next mass, continue the orbit by shooting from the previous one."""
    edge_w0_max: float = 20.0
    """Largest initial heave velocity of the bisection [m/s]."""
    edge_horizon: float = 5.0
    """Time after which a bisection run that has not diverged counts as recovered [s]."""
    edge_bisections: int = 44
    """Bisection steps (44 halvings of 20 m/s: about 1e-12 m/s)."""

    def __post_init__(self):
        for f in ("duration", "rtol", "atol", "eq_tol", "rel_tol", "shooting_tol", "edge_w0_max",
                  "edge_horizon"):
            check_number(f"BifurcationSettings.{f}", getattr(self, f), 0, open_low=True)
        check_number("BifurcationSettings.transient", self.transient, 0, self.duration,
                     open_high=True, unit="s (the upper end is the duration)")
        check_number("BifurcationSettings.output_dt", self.output_dt, 0,
                     (self.duration - self.transient) / 20, open_low=True, unit="s")
        check_number("BifurcationSettings.seeds", self.seeds, 1, MAX_SEEDS, strict=True)
        if len(self.ic_box) != 4 or any(not (v >= 0 and math.isfinite(v)) for v in self.ic_box):
            raise InputError(f"BifurcationSettings.ic_box = {self.ic_box!r} must be 4 finite "
                             "half-widths >= 0 (z, w, theta, q)")
        check_number("BifurcationSettings.edge_bisections", self.edge_bisections, 1,
                     strict=True)
        check_choice("BifurcationSettings.integrator", self.integrator, FLOW_INTEGRATORS)

    def initial_conditions(self) -> np.ndarray:
        """``seeds x 4`` initial states: level flight at depth 0 first, then the draws."""
        rng = np.random.default_rng(self.seed)
        box = np.asarray(self.ic_box, float)
        draws = rng.uniform(-1.0, 1.0, size=(self.seeds - 1, 4)) * box
        return np.vstack([np.zeros((1, 4)), draws])

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["bounds"] = self.bounds.as_dict()
        return d


def parse_mass_range(text: str) -> np.ndarray:
    """``"LO:HI:N"`` -> N masses from LO to HI kg inclusive (``"M"`` alone: one mass);
    at most :data:`MAX_MASSES`."""
    parts = str(text).split(":")
    try:
        lo, hi, n = parts if len(parts) != 1 else (*parts, *parts, "1")  # "M": M:M:1
        lo, hi, n = float(lo), float(hi), int(n)
    except ValueError:
        raise InputError(f"mass range {text!r} is invalid: expected LO:HI:N (kg, kg, count), "
                         "e.g. 15:35:41") from None
    if not (0 < lo <= hi < math.inf and 1 <= n <= MAX_MASSES) or (n == 1 and hi != lo):
        raise InputError(f"mass range {text!r} is invalid: need 0 < LO <= HI and "
                         f"1 <= N <= {MAX_MASSES:,} (N = 1 only with LO = HI)")
    return np.linspace(lo, hi, n)


def _fmt_values(values) -> str:
    """``values`` ';'-separated, each to 6 significant digits (a complex one as ``a+bj``)."""
    return ";".join(f"{v:.6g}" for v in values)


@document_fields(section="Attributes")
@dataclasses.dataclass
class BifurcationResult:
    """Outcome of :func:`bifurcation`: tidy tables plus the inputs that produced them.

    ``runs``: one dict per (mass, initial condition); ``equilibria``: one per
    mass; ``extrema``: one per point of the diagram (mass, w); ``orbits``: one
    per mass, the periodic orbit on the edge of the basin (empty without edge
    tracking).  Their columns are declared by :data:`RUNS_TABLE`, :data:`EQUILIBRIA_TABLE`,
    :data:`EXTREMA_TABLE` and :data:`ORBITS_TABLE` (``docs/outputs.md``; the rows here lack
    ``gain_set``, which the command's files add).
    """

    gain_set: str
    """The gain set of :data:`BIFURCATION_GAIN_SETS` flown, or ``"custom"`` (settings or a
    gain given)."""
    masses: np.ndarray
    """Total vehicle masses studied [kg]."""
    runs: list
    """One dict per (mass, initial condition)."""
    equilibria: list
    """One dict per mass: the equilibrium and its eigenvalues."""
    extrema: list
    """One dict per extremum of w after the transient: ``mass_kg`` [kg], ``seed`` (the
    initial condition's index), ``classification`` and ``w`` [m/s]."""
    orbits: list
    """One dict per mass: the periodic orbit on the edge of the basin of attraction (empty
    without edge tracking)."""
    gain: np.ndarray
    """The state-feedback gain K, 2 x 4: (delta_e, delta_c) [rad] from (z [m], w [m/s],
    theta [rad], q [rad/s])."""
    settings: StateFeedbackSettings
    """The LQR weights and limits the gain was designed with."""
    delta_max: ActuatorLimits
    """The deflection limits flown [rad]."""
    numerics: BifurcationSettings
    """The numerics and initial conditions used."""
    nominal_mass: float
    """Nominal mass of the vehicle [kg]."""
    wall_time: float
    """Time the study took [s]."""

    def summary(self) -> list[dict]:
        """Per mass: counts of each outcome, the w range after the transient, max Re(eig)."""
        out = []
        for mass, eq in zip(self.masses, self.equilibria, strict=True):
            runs = [r for r in self.runs if r["mass_kg"] == mass]
            counts = {k: sum(r["classification"] == k for r in runs)
                      for k in (*MOTION_KINDS, "diverged")}
            w = [v for r in runs if r["classification"] != "diverged"
                 for v in (r["w_min"], r["w_max"])]
            out.append({"mass_kg": float(mass), **{f"n_{k}": v for k, v in counts.items()},
                        "w_low": min(w) if w else math.nan, "w_high": max(w) if w else math.nan,
                        "w_equilibrium": eq["w_eq"], "max_real_eig": eq["max_real_eig"]})
        return out

    def metadata(self) -> dict:
        return {
            "gain_set": self.gain_set,
            "gain_K": self.gain.tolist(),
            "gain_K_rows": ["delta_e", "delta_c"],
            "gain_K_columns": list(STATES),
            "state_feedback_settings": self.settings.as_dict(),
            "actuator_delta_max": list(self.delta_max.as_tuple()),
            "nominal_mass_kg": self.nominal_mass,
            "masses_kg": self.masses.tolist(),
            "numerics": self.numerics.as_dict(),
            "wall_time_s": self.wall_time,
        }

    def plot(self, axes=None, *, label: str | None = None, paper_band=(25.0, 27.0)):
        """Fig. 2 style: w extrema against mass, with eigenvalues, Floquet moduli and counts.

        Drawn by :func:`supercav_ctrl.report.analysis_plots.plot_bifurcation` (the panels are
        described there); ``axes``: two or three matplotlib axes (created, three,
        through pyplot if None).  Returns the artists.
        """
        from ..report.analysis_plots import plot_bifurcation

        return plot_bifurcation(self, axes, label=label, paper_band=paper_band)


# ----------------------------------------------------------------------------- tables
# The tables the command writes (supercav_ctrl.report.bifurcation), declared beside the
# functions that make their rows; a column without a docstring is one of bifurcation.csv's.
@table("bifurcation", "bifurcation.csv", "one gain set x mass x initial condition",
       sparse=("diverged_reason", "w_extrema", "floquet_multipliers", "limit_cycle_stable"))
class RUNS_TABLE:
    gain_set: str
    """[text] gain set of the controlled vehicle (default, soft, ...)"""
    mass_kg: float
    """[kg] total mass of the vehicle"""
    mass_change_kg: float
    """[kg] total mass minus the nominal mass"""
    seed: int
    """[-] initial condition: 0 = level flight, k > 0 the k-th seeded perturbation"""
    z0: float
    """[m] initial depth deviation"""
    w0: float
    """[m/s] initial heave velocity"""
    theta0: float
    """[rad] initial pitch angle"""
    q0: float
    """[rad/s] initial pitch rate"""
    classification: str
    """[text] equilibrium, periodic, other or diverged (after the transient)"""
    trend: str
    """[text] steady, decaying, repeating, growing or irregular (amplitude of w after the
    transient)"""
    diverged_at_s: float
    """[s] time the run left the model's domain (nan if it did not)"""
    diverged_reason: str
    """[text] which bound it crossed (empty if it did not)"""
    n_w_extrema: int
    """[-] number of distinct extrema of w after the transient"""
    w_extrema: str
    """[m/s] the distinct extrema of w after the transient, ';'-separated (empty: no motion
    recorded)"""
    w_min: float
    """[m/s] smallest w after the transient"""
    w_max: float
    """[m/s] largest w after the transient"""
    period_s: float
    """[s] period of the oscillation (nan if none)"""
    maxima_per_period: int
    """[-] maxima of w per period"""
    orbit_converged: bool
    """[bool] the shooting method converged on a periodic orbit"""
    orbit_period_s: float
    """[s] period of the converged orbit"""
    orbit_residual: float
    """[-] residual of the shooting method"""
    floquet_multipliers: str
    """[-] Floquet multipliers of the orbit, ';'-separated (empty unless an orbit
    converged)"""
    floquet_max_nontrivial: float
    """[-] largest modulus of the non-trivial multipliers (< 1: stable orbit)"""
    limit_cycle_stable: str
    """[bool] the orbit is stable (empty unless shooting converged)"""
    max_abs_wc_transient: float
    """[m/s] largest |w_c| (transom immersion speed) in the transient"""
    planed_in_transient: bool
    """[bool] the transom planed during the transient"""
    max_abs_wc_late: float
    """[m/s] largest |w_c| after the transient"""
    final_z: float
    """[m] depth at the end"""
    final_w: float
    """[m/s] heave velocity at the end"""
    final_theta: float
    """[rad] pitch angle at the end"""
    final_q: float
    """[rad/s] pitch rate at the end"""
    distance_to_equilibrium: float
    """[-] largest difference of a state from the equilibrium at the end, in that state's
    unit"""


#: A row of ``bifurcation.csv`` before anything is known of its run: its columns empty (0,
#: False, nan or "", by their type), to be filled as far as the run goes.
_BLANK_RUN = {name: {"str": "", "bool": False, "int": 0}.get(kind, math.nan)
              for name, kind in RUNS_TABLE.types.items() if name != "gain_set"}


@table("bifurcation", "extrema.csv", "one point of the diagram")
class EXTREMA_TABLE:
    gain_set: str
    mass_kg: float
    seed: int
    classification: str
    w: float
    """[m/s] an extremum of w after the transient"""


@table("bifurcation", "eigenvalues.csv",
       "one gain set x mass: the equilibrium and its eigenvalues")
class EQUILIBRIA_TABLE:
    gain_set: str
    mass_kg: float
    mass_change_kg: float
    converged: bool
    """[bool] the equilibrium's root solve converged"""
    residual: float
    """[-] residual of the root solve"""
    z_eq: float
    """[m] equilibrium depth deviation"""
    w_eq: float
    """[m/s] equilibrium heave velocity"""
    theta_eq: float
    """[rad] equilibrium pitch angle"""
    q_eq: float
    """[rad/s] equilibrium pitch rate"""
    wc_eq: float
    """[m/s] equilibrium transom immersion speed w_c"""
    planing_onset: float
    """[m/s] |w_c| at which the transom starts to plane"""
    kink_margin: float
    """[m/s] planing onset minus |w_c| at the equilibrium (distance to the kink of the
    planing force)"""
    tail_in_cavity: bool
    """[bool] the transom is inside the cavity at the equilibrium"""
    delta_e_eq: float
    """[rad] fin deflection at the equilibrium"""
    delta_c_eq: float
    """[rad] cavitator deflection at the equilibrium"""
    at_limit: bool
    """[bool] a deflection is at its limit at the equilibrium"""
    max_real_eig: float
    """[1/s] largest real part of the equilibrium's eigenvalues (nan if the solve failed)"""
    stable: bool
    """[bool] the equilibrium is asymptotically stable"""
    eigenvalues: float = "eig<k>_<part>"
    """[1/s] <part> part of eigenvalue <k> of the equilibrium (k = 1 ... 4, by decreasing
    real part; nan if the solve failed)"""


@table("bifurcation", "orbits.csv", "one gain set x mass: the periodic orbit on the edge of "
       "the basin of attraction", sparse=("orbit_method",))
class ORBITS_TABLE:
    gain_set: str
    mass_kg: float
    mass_change_kg: float
    edge_w0: float
    """[m/s] critical initial heave velocity from level flight (nan if level flight itself is
    lost or nothing is lost up to --edge-w0-max)"""
    orbit_found: bool
    """[bool] a periodic orbit was found (the columns after orbit_method are nan if not)"""
    orbit_method: str
    """[text] how it was found: edge (tracking) or continuation (empty: not found)"""
    period_s: float
    """[s] period of the orbit"""
    frequency_hz: float
    """[Hz] frequency of the orbit"""
    w_max: float
    """[m/s] largest w on the orbit"""
    w_min: float
    """[m/s] smallest w on the orbit"""
    wc_max: float
    """[m/s] largest w_c on the orbit"""
    wc_min: float
    """[m/s] smallest w_c on the orbit"""
    tail_slap: bool
    """[bool] the transom planes on both sides of the cavity along the orbit"""
    planing_fraction: float
    """[-] fraction of the period spent planing"""
    saturated_fraction: float
    """[-] fraction of the period with a deflection at its limit"""
    n_w_extrema: int
    """[-] number of distinct extrema of w over the period"""
    w_extrema: str
    """[m/s] the distinct extrema of w over the period, ';'-separated"""
    z0: float
    """[m] depth deviation of the orbit's state where the shooting started"""
    w0: float
    """[m/s] heave velocity of that state"""
    theta0: float
    """[rad] pitch angle of that state"""
    q0: float
    """[rad/s] pitch rate of that state"""
    floquet_multipliers: str
    trivial_multiplier: float
    """[-] the multiplier of the flow direction (ideally 1)"""
    floquet_max_nontrivial: float
    stable: bool
    """[bool] the orbit is stable"""
    residual: float
    """[-] residual of the shooting method"""
    iterations: int
    """[-] iterations of the shooting method"""


def _states(pattern, x) -> dict:
    """The states ``x`` as columns: ``pattern`` (``"{}0"``) filled with each state's name."""
    return {pattern.format(name): v for name, v in zip(STATES, x, strict=True)}


def _wc(flow, x):
    """The transom immersion speed w_c of the state(s) ``x`` (states as rows)."""
    return planing_velocity(x[1], x[3], flow.vehicle.coefficients, flow.variant)


def _at_limit(flow, de, dc, tol):
    """Where a deflection is at its limit (within ``tol`` rad)."""
    lim = flow.delta_max.as_tuple()
    return (np.abs(de) >= lim[0] - tol) | (np.abs(dc) >= lim[1] - tol)


def _grid_runs(shared, items, _threads) -> list:
    """The batch's work (``shared``: the flow, the settings and the simulation options): each
    ``((mass index, seed), (mass, dm, seed, x0, equilibrium))`` flown by :func:`_grid_run`."""
    return [(key, _grid_run(*shared, *item)) for key, item in items]


def _grid_run(flow, s, sim, mass, dm, k, x0, eq) -> tuple[dict, list]:
    """One initial condition flown (``sim``: the options of :func:`simulate_flow`),
    classified, its orbit refined: its row of ``bifurcation.csv`` and its extrema."""
    onset = flow.vehicle.planing_onset_speed
    traj = simulate_flow(flow, x0, s.duration, [dm], **sim)
    late = traj.t >= s.transient
    x_end = traj.x[:, -1]
    wc = np.abs(_wc(flow, traj.x))
    row = {**_BLANK_RUN, "mass_kg": mass, "mass_change_kg": dm, "seed": int(k),
           **_states("{}0", x0), "max_abs_wc_transient": float(wc[~late].max(initial=0.0)),
           "planed_in_transient": bool(np.any(wc[~late] > onset)),
           **_states("final_{}", x_end)}
    if not traj.completed:
        row.update(classification="diverged", diverged_at_s=traj.t_stop,
                   diverged_reason=s.bounds.reason(x_end, 0.0))
        return row, []
    motion = classify_motion(traj.t[late], traj.x[1, late], eq_tol=s.eq_tol,
                             rel_tol=s.rel_tol)
    row.update(classification=motion.kind, trend=motion.trend,
               n_w_extrema=motion.n_extrema, w_extrema=_fmt_values(motion.extrema),
               w_min=float(traj.x[1, late].min()), w_max=float(traj.x[1, late].max()),
               period_s=motion.period, maxima_per_period=motion.maxima_per_period,
               max_abs_wc_late=float(wc[late].max()))
    if eq.converged:
        row["distance_to_equilibrium"] = float(np.max(np.abs(x_end - eq.state)))
    if motion.kind == "periodic" and s.shooting:  # from the maximum a period before the last
        tmax, _ = local_extrema(traj.t[late], traj.x[1, late], "max")
        i = int(np.argmin(np.abs(traj.t - tmax[-motion.maxima_per_period - 1])))
        orbit = try_periodic_orbit(flow, traj.x[:, i], motion.period, [dm],
                                   tol=s.shooting_tol)
        if orbit is not None:
            row.update(orbit_converged=orbit.converged, orbit_period_s=orbit.period,
                       orbit_residual=orbit.residual,
                       floquet_multipliers=_fmt_values(orbit.multipliers.astype(complex)),
                       floquet_max_nontrivial=orbit.max_nontrivial_modulus,
                       limit_cycle_stable=orbit.stable if orbit.converged else "")
    return row, [{"mass_kg": mass, "seed": int(k), "classification": motion.kind,
                  "w": float(w)} for w in motion.extrema]


def _equilibrium_columns(flow, mass, dm, eq):
    x = eq.state
    wc = float(_wc(flow, x))
    onset = flow.vehicle.planing_onset_speed
    de, dc = (float(v) for v in flow.deflections(x))
    row = {"mass_kg": float(mass), "mass_change_kg": float(dm),
           "converged": eq.converged, "residual": eq.residual, **_states("{}_eq", x),
           "wc_eq": wc, "planing_onset": onset, "kink_margin": onset - abs(wc),
           "tail_in_cavity": abs(wc) <= onset, "delta_e_eq": de, "delta_c_eq": dc,
           "at_limit": bool(_at_limit(flow, de, dc, 1e-12)),
           "max_real_eig": eq.max_real if eq.converged else math.nan,  # nan: not a root
           "stable": eq.stable}
    for i, lam in enumerate(eq.eigenvalues, 1):
        row[f"eig{i}_real"] = float(lam.real) if eq.converged else math.nan
        row[f"eig{i}_imag"] = float(lam.imag) if eq.converged else math.nan
    return row


def _edge_orbit(flow, mass, dm, previous, s, sim):
    """Edge of the basin along w0 and the periodic orbit on it (one row of ``orbits``)."""
    edge = track_edge(flow, lambda a: np.array([0.0, a, 0.0, 0.0]), 0.0, s.edge_w0_max, [dm],
                      horizon=s.edge_horizon, bisections=s.edge_bisections, **sim)
    orbit, how = None, ""
    if previous is not None:  # natural-parameter continuation from the previous mass
        cand = try_periodic_orbit(flow, previous.state, previous.period, [dm],
                                  tol=s.shooting_tol, max_iter=15)
        if cand is not None and cand.converged and 0.5 < cand.period / previous.period < 2:
            orbit, how = cand, "continuation"
    if orbit is None and edge is not None:
        orbit = orbit_from_edge(flow, edge[1], [dm], tol=s.shooting_tol)
        how = "edge" if orbit is not None else ""
    row = {"mass_kg": float(mass), "mass_change_kg": dm,
           "edge_w0": math.nan if edge is None else edge[0],
           "orbit_found": orbit is not None, "orbit_method": how}
    if orbit is None:
        return row, None
    t, x = orbit_samples(flow, orbit, [dm])
    w = x[1]
    wc = _wc(flow, x)
    onset = flow.vehicle.planing_onset_speed
    amp = float(np.ptp(w))
    ext = []
    for kind in ("max", "min"):  # extrema over one period, the ends wrapped around
        _, v = local_extrema(np.concatenate([t - t[-1], t[1:]]), np.concatenate([w, w[1:]]),
                              kind)
        ext.extend(v)
    ext = cluster(ext, 1e-4 * amp + s.eq_tol)
    de, dc = np.array([flow.deflections(xi) for xi in x.T]).T
    row.update({
        "period_s": orbit.period, "frequency_hz": 1.0 / orbit.period,
        "w_max": float(w.max()), "w_min": float(w.min()),
        "wc_max": float(wc.max()), "wc_min": float(wc.min()),
        "tail_slap": bool(wc.max() > onset and wc.min() < -onset),
        "planing_fraction": float(np.mean(np.abs(wc) > onset)),
        "saturated_fraction": float(np.mean(_at_limit(flow, de, dc, 1e-9))),
        "n_w_extrema": int(ext.size), "w_extrema": _fmt_values(ext),
        **_states("{}0", orbit.state),
        "floquet_multipliers": _fmt_values(orbit.multipliers.astype(complex)),
        "trivial_multiplier": float(abs(orbit.multipliers[orbit.trivial_index])),
        "floquet_max_nontrivial": orbit.max_nontrivial_modulus,
        "stable": orbit.stable, "residual": orbit.residual, "iterations": orbit.iterations,
    })
    return row, orbit


def _continued_equilibrium(flow, guess, dm, max_solves: int = 400) -> Equilibrium:
    """Equilibrium at mass change ``dm``: from ``guess``, else continued from the nominal.

    At the nominal mass the level-flight trim (x = 0) is an exact equilibrium
    of the loop; the fallback follows the branch from there in mass steps
    that halve when a solve fails (as at the planing kink, where the branch
    turns sharply) and grow again after a success.
    """
    eq = find_equilibrium(flow, guess, [dm])
    if eq.converged or dm == 0.0:
        return eq
    x, d, h = np.zeros(4), 0.0, dm / 20.0
    for _ in range(max_solves):
        trial = d + h if abs(h) < abs(dm - d) else dm
        eq = find_equilibrium(flow, x, [trial])
        if eq.converged:
            x, d = eq.state, trial
            if d == dm:
                return eq
            h *= 2.0
        else:
            h *= 0.5
            if abs(h) < 1e-6 * max(1.0, abs(dm)):
                return eq
    return eq


@renamed(params="vehicle", limits="delta_max")
def bifurcation(masses, *, gain_set: str = "default",
                settings: StateFeedbackSettings | None = None, gain=None, delta_max="default",
                vehicle: VehicleParams | None = None, variant: str = "dk",
                numerics: BifurcationSettings | None = None, progress=False,
                jobs: int | None = None, parallel: str = "auto",
                **numerics_changes) -> BifurcationResult:
    """Brute-force bifurcation diagram of the state-feedback loop against the total mass.

    Parameters
    ----------
    masses : array_like or str
        Total vehicle masses [kg], or ``"LO:HI:N"``.  The plant gets
        ``mass_change = M - M_nominal`` (inertia scaled with the mass).
    gain_set : str
        Key of :data:`BIFURCATION_GAIN_SETS` (ignored if ``settings`` is given).
    settings : StateFeedbackSettings, optional
        LQR weights and limits of the controller.
    gain : array (2, 4), optional
        Use this K instead of the LQR gain.
    delta_max : "default", None, float or pair
        Deflection limits: ``"default"`` the settings' (+-0.35 rad,
        pitch-priority allocation); None: unlimited.
    vehicle : VehicleParams, optional
        The nominal vehicle (default ``VehicleParams()``): the gain is designed at its
        trim, and its mass is the nominal mass.
    variant : {"dk", "appendix-a"}
        Model variant of the plant and of the design.
    numerics : BifurcationSettings, optional
        Durations, initial conditions, tolerances (default ``BifurcationSettings()``).
    progress : bool
        Show a tqdm progress bar.
    jobs : int, optional
        Cores for the grid of masses x initial conditions (default: all).
    parallel : {"auto", "threads", "processes"}
        How the grid runs (:func:`~supercav_ctrl.runs.batch.run_batch`): ``"auto"``
        forks worker processes from :data:`~supercav_ctrl.runs.batch.PROCESS_POINTS`
        runs where the platform can; the equilibria and the basin's edge are continued
        from mass to mass, in order, in this process.
    **numerics_changes
        Override fields of ``numerics`` (``seeds=4``, ``duration=20.0``, ...).

    Returns
    -------
    BifurcationResult

    Raises
    ------
    ValueError
        For masses that are not finite and > 0 kg, or a bad setting.
    TypeError
        For a keyword argument that is not a :class:`BifurcationSettings` field.

    Notes
    -----
    For each mass: the equilibrium is found by a root solve continued from the
    previous mass (from level flight for the first) and its eigenvalues taken
    from the casadi Jacobian (one-sided at the planing onset or at a
    deflection limit: ``kink_margin`` and ``at_limit`` say how close it is).
    Every initial condition is simulated for ``duration`` s by
    ``numerics.integrator`` (casadi's cvodes by default, or a ``solve_ivp``
    method; runs leaving ``numerics.bounds`` are ``"diverged"``, with the
    time); the w signal after ``transient`` s is classified by
    :func:`classify_motion`, and a periodic one is refined by
    :func:`~.invariant_sets.periodic_orbit` from the last sampled maximum of w.
    """
    t_start = _time.perf_counter()
    if isinstance(masses, str):
        masses = parse_mass_range(masses)
    masses = np.atleast_1d(np.asarray(masses, float))
    if masses.ndim != 1 or masses.size == 0 or not np.all(np.isfinite(masses) & (masses > 0)):
        raise InputError("bifurcation: masses must be a non-empty 1-D array of finite total "
                         "masses > 0 kg")
    s = with_overrides(numerics, BifurcationSettings, numerics_changes, "bifurcation")
    flow = closed_loop_flow(vehicle, gain_set=gain_set, settings=settings, gain=gain,
                            delta_max=delta_max, variant=variant)
    nominal = flow.vehicle.mass  # the vehicle given, or the default one
    ics = s.initial_conditions()
    sim = {"output_dt": s.output_dt, "integrator": s.integrator, "rtol": s.rtol, "atol": s.atol,
           "stop": _domain_stop(s.bounds)}  # every run's: the grid's and the edge's
    jobs = executor_of("local", parallel, None, jobs)
    equilibria, orbits, items = [], [], []
    guess = np.zeros(4)
    previous_orbit = None
    for m, mass in enumerate(masses):  # continued from mass to mass: in order, here
        dm = float(mass - nominal)
        eq = _continued_equilibrium(flow, guess, dm)
        if eq.converged:
            guess = eq.state
        equilibria.append(_equilibrium_columns(flow, mass, dm, eq))
        if s.edge_tracking:
            row, previous_orbit = _edge_orbit(flow, mass, dm, previous_orbit, s, sim)
            orbits.append(row)
        items += [((m, k), (float(mass), dm, k, x0, eq)) for k, x0 in enumerate(ics)]
    mode, chunk = local_mode(parallel, "local", jobs, len(items), chunk=4)
    label = "custom" if settings is not None or gain is not None else gain_set
    done = run_batch([items[i:i + chunk] for i in range(0, len(items), chunk)], _grid_runs,
                     (flow, s, sim), parallel=mode, jobs=jobs,
                     progress=f"bifurcation {label}" if progress else None)
    runs = [done[key][0] for key, _item in items]
    extrema = [e for key, _item in items for e in done[key][1]]
    return BifurcationResult(
        gain_set=label,
        masses=masses, runs=runs, equilibria=equilibria, extrema=extrema, orbits=orbits,
        gain=flow.gain,
        settings=flow.settings, delta_max=flow.delta_max, numerics=s, nominal_mass=nominal,
        wall_time=_time.perf_counter() - t_start)
