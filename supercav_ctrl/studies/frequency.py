"""The loop in the frequency domain: linearized at its equilibrium, broken, its margins.

:func:`linearize_loop` flies a closed loop to the end of a scenario on the compiled engine
(without its servos and delay, which need not leave it stable: they start at rest), finds
the equilibrium there by Newton's method on the compiled loop's ``update`` (its
casadi Jacobian; least squares, so that a neutral state -- the pitch channel's adaptation
at rest -- keeps the value the flight left it at), and linearizes every block at its own
operating point: law and traced blocks by the casadi Jacobians of
:func:`~supercav_ctrl.engine.compiler.compile_system` of the block, ``StateSpace`` blocks by
their matrices.  The :class:`LinearLoop` it returns breaks the interconnection (the loop's
``connect_map``) where it is asked:

==========  ======================================================================
break       what is cut
==========  ======================================================================
``delta_e`` the fin, at the plant input (the cavitator's loop closed)
``delta_c`` the cavitator, at the plant input (the fin's loop closed)
``all``     both surfaces at once: the 2x2 loop at the plant input
``z``       the depth measurement into the controller
==========  ======================================================================

and gives the loop transfer L (negative-feedback convention: the loop is 1 + L) as a
python-control ``StateSpace`` (:meth:`LinearLoop.transfer`) or as frequency-response data
(:meth:`LinearLoop.response`), which can replace each Oustaloup filter of the AFOSMC by
the operator it approximates, (j omega)^alpha (``exact=True``).

:func:`margins` reads the margins from L(j omega): for each break the gain and phase
margins of the eigenvalue loci of L (for one loop, L itself; the same numbers as
python-control's ``stability_margins``), the delay margin -- the smallest delay on every
broken channel at once that puts an eigenvalue on -1, tau = ((angle(lambda) + pi) mod
2 pi) / omega at each |lambda| = 1 crossing (for one loop PM/omega_c) -- the disk margin
(balanced, skew 0; the structured singular value of S - I/2 by D-scaling, exact for two
channels) and the peaks of S and T.  :func:`simulated_margin` checks a delay or gain
margin in the nonlinear loop by bisection.

Sliding-mode laws are linearized inside their boundary layer (``sat``: slope k/phi;
``tanh`` the same at the origin); an ideal ``sign`` has no linearization and is refused
(its limit cycle is the describing-function analysis of :mod:`.chattering`).  The
adaptation of the AFOSMC is included: its states are in the loop (at the equilibrium
its rate is zero, its Jacobian is not).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import control as ct
import numpy as np

from ..engine.compiler import compile_system
from ..fractional.oustaloup import zpk_frequency_response
from ..loop.assembly import ClosedLoop, ScenarioSignals
from ..loop.hardware import RANGES, Hardware
from ..loop.scenarios import Scenario
from ..loop.scenarios import step as step_scenario
from ..model.domain import SimulationError
from ..model.errors import InputError, check_choice
from ..runs.simulation import simulate

__all__ = ["BREAKS", "LinearLoop", "linearize_loop", "margins", "loop_margins",
           "frequency_grid", "simulated_margin", "holds"]

#: Where a loop is broken: the block outputs whose every connection is cut.
BREAKS = {"delta_e": (("actuator", "delta_e"),), "delta_c": (("actuator", "delta_c"),),
          "all": (("actuator", "delta_e"), ("actuator", "delta_c")), "z": (("vehicle", "z"),)}


def frequency_grid(loop, n: int = 2000) -> np.ndarray:
    """Frequencies of the analysis [rad/s]: 1e-2 to 1e4 (below the Nyquist frequency of a
    sampled-data loop), ``n`` of them, logarithmic."""
    top = 1e4 if not loop.dt else min(1e4, 0.999 * math.pi / loop.dt)
    return np.logspace(-2.0, math.log10(top), n)


def _fractional_specs(block):
    """``({(output, input): (alpha, m)}, approximation)`` of a block that declares what its
    outputs approximate -- output = s^m O_alpha(s) input (strictly proper part), the filters
    ``approximation.zpk(alpha)`` -- as the AFOSMC's Oustaloup bank does
    (:func:`~supercav_ctrl.controllers.afosmc.fractional_bank`); None for any other."""
    specs = getattr(block, "fractional_specs", None)
    return None if specs is None else (specs, block.oustaloup_settings)


@dataclasses.dataclass
class LinearLoop:
    """A closed loop linearized block by block at an equilibrium (:func:`linearize_loop`).

    Attributes
    ----------
    loop : ClosedLoop
        The loop linearized.
    params : dict
        The python-control parameter overrides it was linearized with.
    scenario : Scenario
        The scenario flown to the equilibrium.
    time : float
        The end of the scenario [s] (the exogenous signals are taken there).
    state : ndarray
        The equilibrium (the loop's states, in its order).
    residual : float
        Largest entry of the loop's update at ``state`` (its derivative, or the change over
        a sample) after Newton's method.
    blocks : list of (A, B, C, D)
        Each block's linearization, in the order of ``loop.syslist``.
    closed_loop_poles : ndarray
        Eigenvalues of the linearized closed loop (continuous: s-plane; sampled: z-plane).
    """

    loop: ClosedLoop
    params: dict
    scenario: Scenario
    time: float
    state: np.ndarray
    residual: float
    blocks: list
    closed_loop_poles: np.ndarray = None

    def __post_init__(self):
        A, *_ = self._closed(())
        self.closed_loop_poles = np.linalg.eigvals(A) if A.size else np.zeros(0)

    @property
    def fractional(self) -> bool:
        """Whether the loop is continuous with Oustaloup filters (``exact=True`` applies)."""
        return not self.loop.dt and any(_fractional_specs(b) for b in self.loop.syslist)

    @property
    def max_real_pole(self) -> float:
        """Largest real part of the closed-loop poles [1/s] (of log(z)/Ts for a sampled
        loop): 0 for a neutral state (the AFOSMC's pitch adaptation at rest, whose regressor
        is zero), about 0 for the STWSMC's pole pair at +-j sqrt(ki/phi)."""
        p = self.closed_loop_poles
        if self.loop.dt:
            p = np.log(np.maximum(np.abs(p), 1e-300)) / self.loop.dt
        return float(np.max(p.real)) if p.size else -math.inf

    def _cut(self, where):
        check_choice("break", where, BREAKS)
        names = [b.name for b in self.loop.syslist]
        return [self.loop.output_offset[names.index(blk)]
                + self.loop.syslist[names.index(blk)].output_index[sig]
                for blk, sig in BREAKS[where]]

    def _maps(self, cut):
        M = np.asarray(self.loop.connect_map, dtype=float)
        E, S = M[:, cut].copy(), np.eye(M.shape[1])[cut]
        M = M.copy()
        M[:, cut] = 0.0
        return M, E, S

    def _closed(self, cut):
        """``(A, B, C, D)`` from the injections at the cut to the cut signals (T = -L)."""
        from scipy.linalg import block_diag

        A, B, C, D = (block_diag(*[b[i] for b in self.blocks]) for i in range(4))
        M, E, S = self._maps(list(cut))
        H = np.linalg.inv(np.eye(D.shape[0]) - D @ M)
        return (A + B @ M @ H @ C, B @ (M @ H @ D @ E + E), S @ H @ C, S @ H @ D @ E)

    def transfer(self, where: str = "delta_e") -> ct.StateSpace:
        """The loop transfer L at break ``where`` (:data:`BREAKS`) as a ``StateSpace`` (its
        states those of the loop; the Oustaloup realizations as they are)."""
        A, B, C, D = self._closed(self._cut(where))
        labels = [sig for _blk, sig in BREAKS[where]]
        return ct.ss(A, B, -C, -D, self.loop.dt, inputs=labels, outputs=labels,
                     name=f"L_{where}")

    def evaluate(self, where: str, omega, exact: bool = False) -> np.ndarray:
        """L(j omega) at break ``where``, shape (channels, channels, len(omega)): every
        block's frequency response, the interconnection solved at each frequency; with
        ``exact`` each Oustaloup filter replaced by (j omega)^alpha."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        M, E, S = self._maps(self._cut(where))
        G = self._blocks_response(omega, exact)
        T = S @ np.linalg.solve(np.eye(M.shape[1]) - G @ M, G @ E)
        return -np.moveaxis(T, 0, -1)

    def _blocks_response(self, omega, exact):
        """The blocks' frequency responses side by side, (len(omega), outputs, inputs) (the
        last grid's kept: every break reads the same)."""
        key = (omega.tobytes(), exact)
        if getattr(self, "_last", (None,))[0] == key:
            return self._last[1]
        dt = self.loop.dt
        s = np.exp(1j * omega * dt) if dt else 1j * omega
        G = np.zeros((omega.size, *np.shape(self.loop.connect_map)[::-1]), dtype=complex)
        ro = ri = 0
        for blk, (A, B, C, D) in zip(self.loop.syslist, self.blocks, strict=True):
            no, ni = D.shape
            g = np.broadcast_to(D, (omega.size, no, ni)).astype(complex)
            if A.size:
                g = g + C @ np.linalg.solve(s[:, None, None] * np.eye(A.shape[0]) - A, B)
            if exact and not dt and (fr := _fractional_specs(blk)):
                for (out, inp), (alpha, m) in fr[0].items():
                    rational = zpk_frequency_response(*fr[1].zpk(alpha), omega)
                    g[:, blk.output_index[out], blk.input_index[inp]] += \
                        (1j * omega) ** m * ((1j * omega) ** alpha - rational)
            G[:, ro:ro + no, ri:ri + ni] = g
            ro, ri = ro + no, ri + ni
        if omega.size > 1:
            self._last = (key, G)
        return G

    def response(self, where: str = "delta_e", omega=None, exact: bool = False) -> ct.FRD:
        """L at break ``where`` as python-control frequency-response data."""
        omega = frequency_grid(self.loop) if omega is None else np.asarray(omega)
        return ct.frd(self.evaluate(where, omega, exact), omega, name=f"L_{where}")


def _linearize_block(blk, loop, params, t, x, u):
    """``(A, B, C, D)`` of one block at ``(t, x, u)``."""
    import casadi as ca

    if isinstance(blk, ScenarioSignals):  # the scenario: no perturbation
        return np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((blk.noutputs, 0)), \
            np.zeros((blk.noutputs, 0))
    if isinstance(blk, ct.StateSpace):
        return tuple(np.asarray(M, dtype=float) for M in (blk.A, blk.B, blk.C, blk.D))
    eff = {**blk.params, **loop.params, **(params or {})}
    cs = compile_system(blk, eff)
    p = cs.pack(blk, eff)
    X, U = ca.SX.sym("x", blk.nstates), ca.SX.sym("u", blk.ninputs)
    f, g = cs.update(t, X, U, p), cs.output(t, X, U, p)
    jac = ca.Function("block_jacobians", [X, U], [ca.jacobian(f, X), ca.jacobian(f, U),
                                      ca.jacobian(g, X), ca.jacobian(g, U)])
    return tuple(np.array(M, dtype=float).reshape(M.shape) for M in jac(x, u))


def linearize_loop(loop: ClosedLoop, scenario: Scenario | None = None, *, params=None,
                   tol: float = 1e-9, **numerics) -> LinearLoop:
    """Linearize ``loop`` at its equilibrium at the end of ``scenario`` (module docstring).

    Parameters
    ----------
    loop : ClosedLoop
    scenario : Scenario, optional
        Flown on the casadi engine to find the equilibrium (default: the 3 m step).
    params : dict, optional
        python-control parameter overrides (as :func:`~supercav_ctrl.simulate`).
    tol : float
        Newton's method stops when every entry of the update is below ``tol`` (in each
        state's unit per second; per sample in a sampled-data loop).
    **numerics
        Engine options of the flight (``rtol``, ``atol``, ...).

    Returns
    -------
    LinearLoop

    Raises
    ------
    InputError
        For a controller with the ideal ``sign`` (no linearization).
    SimulationError
        If the flight is lost, or Newton's method finds no equilibrium.
    """
    import casadi as ca

    scenario = scenario if scenario is not None else step_scenario()
    if getattr(getattr(loop.controller, "settings", None), "switching", None) == "sign":
        raise InputError("the ideal sign has no linearization (its derivative is zero "
                         "except where it jumps): analyse it by describing functions "
                         "(supercav-ctrl chattering), or set switching=sat or tanh")
    flown = loop
    if loop.hardware is not None and not loop.hardware.ideal:  # servos and delay need not be
        flown = loop.rebuilt(hardware=Hardware(gain=loop.hardware.gain))  # stable
    hw_params = {k: v for k, v in (params or {}).items() if k in flown.params}
    resp = simulate(flown, scenario, engine="casadi", params=hw_params, **numerics)
    t = float(resp.time[-1])
    x = loop.initial_state({k: v for k, v in zip(flown.state_labels, resp.states[:, -1],
                                                 strict=True) if k in loop.state_index})
    cs = compile_system(loop, params)
    p = cs.pack(loop, params)
    src = {b.kind: b for b in loop.syslist if isinstance(b, ScenarioSignals)}
    r = np.concatenate([np.asarray(src[kind].signals(t, scenario), dtype=float)
                        for _path, kind, _labels in cs.exogenous])
    X = ca.SX.sym("x", cs.nx)
    F = cs.update(t, X, r, p) - (X if loop.dt else 0)
    newton = ca.Function("newton", [X], [F, ca.jacobian(F, X)])
    for _ in range(50):
        f, J = (np.array(v, dtype=float) for v in newton(x))
        residual = float(np.max(np.abs(f))) if f.size else 0.0
        if residual <= tol:
            break
        x = x - np.linalg.lstsq(J, f.ravel(), rcond=None)[0]
    else:
        raise SimulationError(f"no equilibrium at the end of {scenario.name!r}: Newton's "
                              f"method left a residual of {residual:.3g}", t)
    loop._update_params({**(params or {}), "scenario": scenario})
    ulist, _y = loop._compute_static_io(t, x, np.zeros(0))
    blocks = []
    for i, blk in enumerate(loop.syslist):
        xo, uo = loop.state_offset[i], loop.input_offset[i]
        blocks.append(_linearize_block(blk, loop, params, t, x[xo:xo + blk.nstates],
                                       ulist[uo:uo + blk.ninputs]))
    return LinearLoop(loop, dict(params or {}), scenario, t, x, residual, blocks)


# ----------------------------------------------------------------------------- margins
def _branches(lam):
    """Eigenvalues ``(n_omega, k)`` reordered along the grid so that each column varies
    continuously (nearest permutation at each step)."""
    out = lam.copy()
    perms = list(itertools.permutations(range(lam.shape[1])))
    for i in range(1, lam.shape[0]):
        best = min(perms, key=lambda q: np.sum(np.abs(out[i, list(q)] - out[i - 1])))
        out[i] = out[i, list(best)]
    return out


def _crossings(evaluate, omega, lam, h):
    """``(omega, lambda)`` where ``h(lambda)`` changes sign along a branch of the loci, each
    refined by Brent's method on the eigenvalue nearest the branch."""
    from scipy.optimize import brentq

    found = []
    for b in range(lam.shape[1]):
        v = h(lam[:, b])
        for i in np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0):
            def g(w, ref=lam[i, b]):
                ev = np.linalg.eigvals(evaluate(np.array([w]))[:, :, 0])
                return float(h(ev[np.argmin(np.abs(ev - ref))]))
            w = brentq(g, omega[i], omega[i + 1], xtol=1e-12 * omega[i])
            ev = np.linalg.eigvals(evaluate(np.array([w]))[:, :, 0])
            found.append((w, ev[np.argmin(np.abs(ev - lam[i, b]))]))
    return found


def _mu(M) -> np.ndarray:
    """The structured singular value of each ``M[i]`` (1x1 or 2x2) for scalar complex blocks:
    min over D = diag(d, 1) of the largest singular value of D M D^-1, in closed form (the
    sum of squares |a|^2 + |e|^2 + |b|^2 d^2 + |c|^2/d^2 is least at d^2 = |c|/|b|; the
    bound is exact for up to three blocks)."""
    if M.shape[1] == 1:
        return np.abs(M[:, 0, 0])
    a, b, c, e = M[:, 0, 0], M[:, 0, 1], M[:, 1, 0], M[:, 1, 1]
    F = np.abs(a) ** 2 + np.abs(e) ** 2 + 2 * np.abs(b) * np.abs(c)
    det = np.abs(a * e - b * c)
    return np.sqrt((F + np.sqrt(np.maximum(F ** 2 - 4 * det ** 2, 0.0))) / 2)


def margins(evaluate, omega) -> dict:
    """Margins of a loop transfer L from its frequency response.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(omega) -> L(j omega)``, shape (k, k, len(omega)) (k channels broken).
    omega : ndarray
        The grid crossings are looked for on [rad/s] (they are refined between its points).

    Returns
    -------
    dict
        ``gain_margin_db`` (the one nearest 0 dB, python-control's choice; negative: a gain
        reduction margin; inf: the loci never cross the negative real axis) and
        ``phase_crossover_rad_s``; ``phase_margin_deg`` (the smallest in magnitude) and
        ``crossover_rad_s``; ``delay_margin_s`` (smallest over the crossings; inf without
        one); ``disk_margin`` (balanced); ``peak_sensitivity``, ``peak_complementary`` (the
        largest singular values of S and T on the grid).
    """
    L = evaluate(omega)
    k = L.shape[0]
    lam = _branches(np.linalg.eigvals(np.moveaxis(L, -1, 0)))
    gain = [(w, v) for w, v in _crossings(evaluate, omega, lam, lambda v: np.imag(v))
            if np.real(v) < 0]
    unit = _crossings(evaluate, omega, lam, lambda v: np.log(np.abs(v)))
    out = {"gain_margin_db": math.inf, "phase_crossover_rad_s": math.nan,
           "phase_margin_deg": math.inf, "crossover_rad_s": math.nan,
           "delay_margin_s": math.inf}
    if gain:
        w, v = min(gain, key=lambda c: abs(math.log(abs(c[1]))))
        out.update(gain_margin_db=-20 * math.log10(abs(v)), phase_crossover_rad_s=w)
    if unit:
        pm = [(w, float(np.remainder(np.angle(v, deg=True), 360.0) - 180.0)) for w, v in unit]
        w, p = min(pm, key=lambda c: abs(c[1]))
        delays = [float(np.remainder(np.angle(v) + math.pi, 2 * math.pi)) / w for w, v in unit]
        out.update(phase_margin_deg=p, crossover_rad_s=w, delay_margin_s=min(delays))
    eye = np.eye(k)
    Sg = np.linalg.inv(eye + np.moveaxis(L, -1, 0))
    Tg = eye - Sg
    out["peak_sensitivity"] = float(np.max(np.linalg.norm(Sg, 2, axis=(1, 2))))
    out["peak_complementary"] = float(np.max(np.linalg.norm(Tg, 2, axis=(1, 2))))
    out["disk_margin"] = float(1.0 / np.max(_mu(Sg - 0.5 * eye)))
    return out


def loop_margins(lin: LinearLoop, breaks=("delta_e", "delta_c", "all", "z"), *, omega=None,
                 exact: bool | None = None) -> list[dict]:
    """The margins (:func:`margins`) of ``lin`` at each break, one row each.

    Parameters
    ----------
    lin : LinearLoop
    breaks : sequence of str
        Where to break it (:data:`BREAKS`).
    omega : ndarray, optional
        The grid [rad/s] (default :func:`frequency_grid`).
    exact : bool, optional
        Add rows with (j omega)^alpha in place of each Oustaloup filter (default: for a
        continuous loop that has them).

    Returns
    -------
    list of dict
        ``loop`` the break, ``operator`` ``"oustaloup"`` (the realization) or ``"exact"``,
        ``max_real_pole`` and the margins.
    """
    omega = frequency_grid(lin.loop) if omega is None else np.asarray(omega)
    forms = [False, True] if (lin.fractional if exact is None else exact) else [False]
    rows = []
    for where in breaks:
        for ex in forms:
            row = {"loop": where, "operator": "exact" if ex else "oustaloup",
                   "max_real_pole": lin.max_real_pole}
            row.update(margins(lambda w, where=where, ex=ex: lin.evaluate(where, w, ex), omega))
            rows.append(row)
    return rows


# ----------------------------------------------------------------------------- checks
def holds(result, *, window: float = 2.0, depth_tol: float = 0.05,
          fin_tol: float = 0.01) -> bool:
    """Whether a run held its depth: finished, within ``depth_tol`` [m] of the command over
    the last ``window`` s, and the fin's peak-to-peak there below ``fin_tol`` [rad] (no
    sustained oscillation)."""
    if result.status != "ok":
        return False
    sig = result.signals
    last = sig["time"] >= sig["time"][-1] - window
    err = np.max(np.abs(sig["z"][last] - sig["z_cmd"][last]), initial=0.0)
    fin = np.ptp(sig["delta_e"][last])
    return bool(err <= depth_tol and fin <= fin_tol)


def simulated_margin(loop: ClosedLoop, scenario: Scenario, kind: str, predicted: float, *,
                     params=None, steps: int = 8, widen: int = 16, **check) -> dict:
    """The margin ``kind`` (``"delay"`` [s] added to the loop's own, or ``"gain"`` [-] on
    both commands) at which the nonlinear loop is lost (:func:`holds` false), by bisection
    on the compiled engine from [predicted/2, 2 predicted] (widened by factors of 4 until it
    brackets: downwards at most ``widen`` times, upwards up to the largest delay or gain of
    :data:`~supercav_ctrl.loop.hardware.RANGES`), ``steps`` halvings in log scale.

    A gain is judged on stability alone (``depth_tol`` infinite: a gain error on the
    commands leaves a steady depth error to a loop without integral action, which is not
    a loss of stability).  A delay, or a gain above 1, holds below the margin and is lost
    above it; a gain below
    1 (a gain reduction margin, of a loop around an unstable vehicle) the other way round.
    Returns ``{"simulated": value, "ratio": simulated/predicted, "runs": n}`` (0 or inf:
    lost, or held, over the whole widened bracket); the delay as Padé of the loop's
    hardware ``pade_order`` (default 5: at the delay margin omega tau = PM <= pi rad, where
    its phase error is below 0.0014 deg).
    """
    from ..runs.simulation import run

    check_choice("kind", kind, ("delay", "gain"))
    base = loop.hardware or Hardware()
    runs = [0]
    check = {"depth_tol": math.inf, **check} if kind == "gain" else check

    def ok(v):
        hw = base.replace(delay=base.delay + v) if kind == "delay" else base.replace(gain=v)
        trial = loop.rebuilt(hardware=hw)
        runs[0] += 1
        return holds(run(trial, scenario, engine="casadi", params=params), **check) == below

    if not (math.isfinite(predicted) and predicted > 0):
        return {"simulated": math.nan, "ratio": math.nan, "runs": 0}
    below = kind == "delay" or predicted > 1  # the side of the margin the loop holds on
    lo, hi = predicted / 2, predicted * 2
    for _ in range(widen):  # a loop linearized on the edge of stability (the STWSMC's) may
        if ok(lo):          # be far from it in the nonlinear loop
            break
        lo /= 4
    else:
        return {"simulated": 0.0, "ratio": 0.0, "runs": runs[0]}
    cap = RANGES[kind][1] - (base.delay if kind == "delay" else 0.0)
    while ok(min(hi, cap)):  # up to the largest delay or gain a Hardware takes
        if hi >= cap:
            return {"simulated": math.inf, "ratio": math.inf, "runs": runs[0]}
        lo, hi = hi, hi * 4
    hi = min(hi, cap)
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    value = math.sqrt(lo * hi)
    return {"simulated": value, "ratio": value / predicted, "runs": runs[0]}
