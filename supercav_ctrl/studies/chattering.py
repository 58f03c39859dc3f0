"""Chattering predicted: the limit cycle of a sign-switching law behind servos, by describing
functions, against the simulated steady-state oscillation.

The linear part the switching term sees.  The switching term of channel i is inside the
law, so it is taken out of the loop's linearization: with ``switching="sat"`` and the
boundary-layer width phi_i a run-time parameter, the closed-loop Jacobian at the
equilibrium is affine in 1/phi_i (:class:`~.frequency.LinearLoop` at two widths),

    J(phi_i) = A0 + b c^T / phi_i,

with c the gradient of s_i: the difference of two Jacobians is rank one, and
G(s) = c^T (sI - A0)^-1 b is the transfer from the unit switching function sw(s_i) to
s_i, the loop around it otherwise linear -- the other channel inside its boundary layer
(loop at a time: its own chattering is not in channel i's prediction).

* The AFOSMC, u_w,i = ... - k_i sign(s_i): a relay of unit height in b; its describing
  function N(a) = 4/(pi a) balances 1 = N(a) G(j omega): the oscillation is where
  G(j omega) is real and positive, with the amplitude a = 4 G(j omega)/pi of s_i.
* The STWSMC, v_i = -k_i |s_i|^(1/2) sign(s_i) + nu_i, nu_i' = -ki_i sign(s_i): b holds
  the nu_i' injection (-ki_i; the |s|^(1/2) term has no slope at s = 0), so the transfer
  from v_i to s_i is G_v = -s G/ki_i, and the super-twisting describing function (Boiko,
  Fridman et al. 2006), N(a, omega) = 1.1128 k_i/sqrt(a) - j 4 ki_i/(pi a omega), balances
  1 + N(a, omega) G_v(j omega) = 0.

The fin's amplitude is the first harmonic through the same linear part, from the gradient
of ``delta_e``.  :func:`simulated_chattering` flies the controller with ``switching="sign"``,
digital at 1e-4 s (the engine's sample-and-hold period for the ideal sign) behind the same
hardware, and measures the oscillation over the last ``window`` seconds.
"""

from __future__ import annotations

import math

import numpy as np

from ..controllers.registry import resolve_controller
from ..engine.compiler import compile_system
from ..loop.assembly import closed_loop
from ..loop.hardware import Hardware
from ..loop.scenarios import step as step_scenario
from ..model.errors import InputError
from ..runs.simulation import run
from .frequency import linearize_loop

__all__ = ["switching_path", "predicted_chattering", "simulated_chattering",
           "chattering_table", "HOLD"]

#: Sample time of the sign-switching controller flown [s] (the engine's hold period).
HOLD = 1e-4


def _gradient(lin, name):
    """Gradient of the loop output ``name`` at the equilibrium, in the loop's states."""
    import casadi as ca

    cs = compile_system(lin.loop, lin.params)
    X = ca.SX.sym("x", cs.nx)
    src = [b for b in lin.loop.syslist if hasattr(b, "kind")]
    r = np.concatenate([np.asarray({b.kind: b for b in src}[k].signals(lin.time, lin.scenario),
                                   dtype=float) for _p, k, _l in cs.exogenous])
    y = cs.output(lin.time, X, r, cs.pack(lin.loop, lin.params))
    row = ca.Function("gradient", [X], [ca.jacobian(y[cs.output_labels.index(name)], X)])
    return np.array(row(lin.state), dtype=float).ravel()


def switching_path(controller: str, channel: int = 1, *, hardware=None, scenario=None,
                   settings=None):
    """``(A0, b, c, c_fin)`` of channel ``channel`` (1: depth, 2: pitch) of a built-in
    sliding-mode controller behind ``hardware``: G(s) = c^T (sI - A0)^-1 b from sw(s_i) to
    s_i, and ``c_fin`` the gradient of the fin (module docstring)."""
    if channel not in (1, 2):
        raise InputError(f"channel = {channel!r} is invalid: 1 (depth) or 2 (pitch)")
    st = {**dict(settings or {}), "switching": "sat"}
    ctrl, spec, _ = resolve_controller(controller, settings=st)
    loop = closed_loop(ctrl, hardware=hardware)
    key = f"phi{channel}"
    phi = float(loop.params[key])
    lins = [linearize_loop(loop, scenario, params={key: w}) for w in (phi, 2 * phi)]
    J = [lin._closed(())[0] for lin in lins]
    P = (J[0] - J[1]) / (1 / phi - 1 / (2 * phi))
    c = _gradient(lins[0], f"s{channel}")
    b = P @ c / (c @ c)
    if np.linalg.norm(P - np.outer(b, c)) > 1e-6 * np.linalg.norm(P):
        raise InputError(f"{spec.name}: the Jacobian is not affine in 1/{key} through s"
                         f"{channel} alone; no single switching path")
    return J[0] - np.outer(b, c) / phi, b, c, _gradient(lins[0], "delta_e")


def predicted_chattering(controller: str, channel: int = 1, *, hardware=None, scenario=None,
                         settings=None, omega=None) -> dict:
    """The describing-function limit cycle of channel ``channel`` with the ideal sign:
    ``{"frequency_rad_s", "s_amplitude", "fin_amplitude"}`` (nan where the harmonic balance
    has no solution on ``omega``: no limit cycle predicted)."""
    from scipy.optimize import brentq

    A0, b, c, cf = switching_path(controller, channel, hardware=hardware, scenario=scenario,
                                  settings=settings)
    ctrl, spec, _ = resolve_controller(controller, settings=settings)
    st = ctrl.settings
    n = A0.shape[0]

    def G(w, row=c):
        return row @ np.linalg.solve(1j * w * np.eye(n) - A0, b)

    omega = np.logspace(0, 4, 2000) if omega is None else np.asarray(omega)
    k = getattr(st, f"k{channel}")
    if spec.name == "stwsmc":
        ki = getattr(st, f"ki{channel}")
        n1, n2 = 1.1128 * k, 4 * ki / math.pi

        def gap(w):  # -1/G_v = N(a, w): X = n1/sqrt(a), Y = -n2/(a w)
            Z = -1.0 / (-1j * w * G(w) / ki)
            return Z.imag + n2 * max(Z.real, 0.0) ** 2 / (n1 ** 2 * w)

        def amplitude(w):
            X = (-1.0 / (-1j * w * G(w) / ki)).real
            return (n1 / X) ** 2 if X > 0 else math.nan
    else:
        def gap(w):
            return G(w).imag

        def amplitude(w):
            return 4 * G(w).real / math.pi
    v = np.array([gap(w) for w in omega])
    roots = [brentq(gap, omega[i], omega[i + 1]) for i in np.flatnonzero(v[:-1] * v[1:] < 0)]
    roots = [w for w in roots if amplitude(w) > 0 and abs(gap(w)) < 1e-6 * (1 + abs(G(w)))]
    if not roots:
        return {"frequency_rad_s": math.nan, "s_amplitude": math.nan, "fin_amplitude": math.nan}
    w = min(roots)
    a = amplitude(w)
    # the first harmonic of sw(s) (unit relay: 4/pi) through the path to the fin
    first = 4 / math.pi if spec.name != "stwsmc" else abs(a / G(w))
    return {"frequency_rad_s": w, "s_amplitude": a, "fin_amplitude": first * abs(G(w, cf))}


def simulated_chattering(controller: str, channel: int = 1, *, hardware=None, scenario=None,
                         settings=None, window: float = 1.0) -> dict:
    """The steady oscillation of ``s{channel}`` and the fin with ``switching="sign"``, the
    controller digital at :data:`HOLD` s: its frequency (the largest peak of the spectrum of
    s over the last ``window`` s) and the half peak-to-peak amplitudes; ``status`` of the
    run."""
    scenario = scenario if scenario is not None else step_scenario()
    ctrl, _spec, _ = resolve_controller(controller, sample_time=HOLD,
                                        settings={**dict(settings or {}), "switching": "sign"})
    res = run(closed_loop(ctrl, hardware=hardware), scenario, engine="casadi")
    out = {"status": res.status, "frequency_rad_s": math.nan, "s_amplitude": math.nan,
           "fin_amplitude": math.nan}
    if res.status != "ok":
        return out
    t = res.signals["time"]
    last = t >= t[-1] - window
    s = res.signals[f"s{channel}"][last]
    spectrum = np.abs(np.fft.rfft((s - s.mean()) * np.hanning(s.size)))
    i = 1 + int(np.argmax(spectrum[1:-1]))
    lo, mid, hi = np.log(spectrum[i - 1:i + 2] + 1e-300)  # the peak between the bins
    shift = 0.5 * (lo - hi) / (lo - 2 * mid + hi)
    out.update(frequency_rad_s=2 * math.pi * (i + shift) / (s.size * HOLD),
               s_amplitude=np.ptp(s) / 2, fin_amplitude=np.ptp(res.signals["delta_e"][last]) / 2)
    return out


def chattering_table(controllers=("afosmc", "stwsmc"), bandwidths=(10, 20, 30, 50), *,
                     channel: int = 1, hardware=None, scenario=None, window: float = 1.0,
                     settings=None):
    """One row per controller x servo bandwidth [Hz]: the predicted and simulated frequency
    and amplitudes of the limit cycle of ``channel``, and their ratios (``settings``: of
    each controller by name, ``{"afosmc": {"k1": 5.0}}``)."""
    base = hardware or Hardware()
    rows = []
    for name in controllers:
        for bw in bandwidths:
            hw = base.replace(bandwidth=float(bw))
            st = (settings or {}).get(name)
            pred = predicted_chattering(name, channel, hardware=hw, scenario=scenario,
                                        settings=st)
            sim = simulated_chattering(name, channel, hardware=hw, scenario=scenario,
                                       settings=st, window=window)
            row = {"controller": name, "bandwidth": float(bw), "rate": hw.rate,
                   "delay": hw.delay, "channel": channel, "status": sim["status"]}
            for key in ("frequency_rad_s", "s_amplitude", "fin_amplitude"):
                row[f"predicted_{key}"], row[f"simulated_{key}"] = pred[key], sim[key]
                row[f"ratio_{key}"] = sim[key] / pred[key]
            rows.append(row)
    return rows
