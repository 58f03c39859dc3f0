"""Fixed-step exponential integration (ETDRK4) of the compiled loops against cvodes: accuracy, cost.

What a fixed-step method would have to deliver to replace cvodes in the engine (issue: speed at
the cost floor), measured on the one compiled loop of each built-in controller:

* the split ``f = L x + N(t, x)``, ``L`` diagonal: ``df_i/dx_i`` wherever it depends on the
  parameters only (the modal Oustaloup bank's poles), integrated exactly; ``N`` by the four
  ETDRK4 stages (Cox & Matthews 2002; with ``L = 0`` this is classical RK4);
* ``h`` = 1 or 2 recording intervals (1 or 2 ms), every breakpoint of the scenario a step
  boundary, the mid-step sample of ``h = 2 ms`` from the method's dense output (variation of
  constants with ``N`` quadratic through the stages, exact for the linear part);
* a stiffness estimate per step, ``h |N(b) - N(a)| / |b - a|`` of the two mid-step stages (the
  estimate DOPRI5 uses), its largest value over the run reported: the quantity a safe
  fixed-step engine would have to bound.

Every metric is compared with cvodes at rtol 1e-10 / atol 1e-12, and so is the engine's default
cvodes (rtol = atol = 1e-6), cvodes with atol 1e-8, and the engine's own variable-order BDF in
C (``integrator="ndf"``, ``supercav_ctrl/engine/ndf.py``) at both: relative errors, a metric at rest
(final and steady-state error, overshoot, chattering below 1 mm, 0.01 %, 0.01 %, 1e-3 rad/s)
relative to that floor; run times are
medians of compiled (C) runs side by side.  Writes
``benchmarks/results/fixed_step.md`` and ``.json``.  Usage: ``python benchmarks/fixed_step.py``.
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from run import _median_time  # benchmarks/ is the script's directory

from supercav_ctrl.loop.reference import reference_signals
from supercav_ctrl.model.ops import casadi_ops

OUT = Path(__file__).resolve().parent / "results"


def etd_phi(z, ca):
    """``exp(z), phi_1(z), phi_2(z), phi_3(z)`` of a casadi column, elementwise.

    Series (to ``z^7``) for ``|z| < 0.1``, where the closed forms lose digits
    to cancellation; exact at ``z = 0`` (``1, 1, 1/2, 1/6``).
    """
    e = ca.exp(z)
    small = ca.fabs(z) < 0.1
    zs = ca.if_else(small, 1.0, z)
    closed = [(e - 1) / zs, (e - 1 - zs) / zs**2, (e - 1 - zs - zs**2 / 2) / zs**3]
    out = [e]
    for k, cf in zip((1, 2, 3), closed, strict=True):
        series = sum(z**j / math.factorial(j + k) for j in range(8))
        out.append(ca.if_else(small, series, cf))
    return out


def fixed_step_plan(segments, dt: float, k: int) -> list[int] | None:
    """Steps of ``k * dt`` in each segment, or None if a segment is not a whole number of
    them (a breakpoint off the step grid)."""
    h = k * dt
    plan = []
    for a, b, _tout, _extra in segments:
        n = (b - a) / h
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            return None
        plan.append(int(round(n)))
    return plan


def build_etdrk4(sim, rows, states: bool, k: int, jit_options: dict | None):
    """The casadi Function ``(x0, p, S) -> ([X,] Y, rho)`` of ETDRK4 at ``h = k * dt``.

    ``sim`` is a cvodes :class:`~supercav_ctrl.engine.simulator.Simulator`
    (its segments, compiled loop, reference shape and guard); ``S`` its
    per-segment scenario numbers; ``Y`` the ``rows`` on the recording grid;
    ``rho`` the largest ``h * rho`` of the run.  Returns None if a breakpoint is
    off the step grid.
    """
    import casadi as ca

    from supercav_ctrl.engine.runner import _exogenous
    from supercav_ctrl.engine.simulator import _SEGMENT_ROWS

    dt = float(sim.time[1] - sim.time[0])
    plan = fixed_step_plan(sim.segments, dt, k)
    if plan is None or k not in (1, 2):
        return None
    h = k * dt
    c = sim.compiled
    nx, ns = sim.nx, len(_SEGMENT_ROWS)
    idx = [sim.rows.index(r) for r in rows]
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", nx)
    p = ca.SX.sym("p", c.np)
    s = ca.SX.sym("s", ns)
    spec = SimpleNamespace(depth=s[0], shape=sim._ref_shape[0], time=s[1],
                           pitch=sim._ref_shape[1])
    ref = reference_signals(t, spec, sim.V, casadi_ops())
    r = ca.vertcat(*_exogenous(c.exogenous, ref, [s[2 + i] for i in range(ns - 2)]))
    f = c.update(t, x, r, p)
    y = c.output(t, x, r, p)[idx]
    keep = sim._guard(x, ref[0])
    # the diagonal linear part: df_i/dx_i where it depends on the parameters only
    jac = ca.jacobian(f, x)
    tx = ca.vertcat(t, x, s)
    lam = ca.vertcat(*[jac[i, i] if not ca.depends_on(jac[i, i], tx) else ca.SX(0)
                       for i in range(nx)])
    coef_sx = []
    for scale in (h, h / 2):
        coef_sx += etd_phi(scale * lam, ca)
    coef = ca.Function("etd_coefficients", [p], [ca.vertcat(lam, *coef_sx)])
    C = ca.SX.sym("c", 9 * nx)
    L, E, p1, p2, p3, E2, q1, q2, q3 = (C[i * nx:(i + 1) * nx] for i in range(9))
    N = ca.Function("explicit_part", [t, x, p, s, C], [f - L * x])
    yfun = ca.Function("recorded", [t, x, p, s], [y])
    # one step: carried state (x, N(x), largest h*rho so far), the step's start time
    Nx = ca.SX.sym("nx", nx)
    rho = ca.SX.sym("rho")
    a = E2 * x + h / 2 * q1 * Nx
    Na = N(t + h / 2, a, p, s, C)
    b = E2 * x + h / 2 * q1 * Na
    Nb = N(t + h / 2, b, p, s, C)
    cc = E2 * a + h / 2 * q1 * (2 * Nb - Nx)
    Nc = N(t + h, cc, p, s, C)
    xn = E * x + h * ((p1 - 3 * p2 + 4 * p3) * Nx + 2 * (p2 - 2 * p3) * (Na + Nb)
                      + (4 * p3 - p2) * Nc)
    xn = keep * xn + (1 - keep) * x
    N1 = N(t + h, xn, p, s, C)
    gap = ca.norm_2(b - a)
    est = ca.if_else(gap > 0, h * ca.norm_2(Nb - Na) / ca.if_else(gap > 0, gap, 1), 0)
    rho_n = ca.if_else(est != est, ca.inf, ca.fmax(rho, est))  # a NaN stage: not a result
    recs = [yfun(t, x, p, s)]
    xs = [x]
    if k == 2:  # the mid-step sample: variation of constants, N quadratic through the stages
        Nm = (Na + Nb) / 2
        xm = (E2 * x + h / 2 * q1 * Nx + h / 4 * q2 * (-3 * Nx + 4 * Nm - N1)
              + h / 4 * q3 * (2 * Nx - 4 * Nm + 2 * N1))
        xm = keep * xm + (1 - keep) * x
        recs.append(yfun(t + h / 2, xm, p, s))
        xs.append(xm)
    outs = [ca.vertcat(xn, N1, rho_n), ca.vertcat(*recs)]
    if states:
        outs.append(ca.vertcat(*xs))
    step = ca.Function("etdrk4_step", [ca.vertcat(x, Nx, rho), t, C, p, s], outs,
                       jit_options or {})
    # the run: segment after segment, each a chain of mapaccum blocks
    X0 = ca.MX.sym("x0", nx)
    P = ca.MX.sym("p", c.np)
    S = ca.MX.sym("s", ns, len(sim.segments))
    CC = coef(P)
    z = None
    Ys, Xs = [], []
    block = 1000
    accs = {}
    xa = X0
    rho_a = ca.MX(0)
    for i, ((a0, _b, _tout, _extra), n) in enumerate(zip(sim.segments, plan, strict=True)):
        Si = S[:, i]
        z = ca.vertcat(xa, N(a0, xa, P, Si, CC), rho_a)
        done = 0
        while done < n:
            m = min(block, n - done)
            if m not in accs:
                accs[m] = step.mapaccum("etdrk4_block", m, [0], [0])
            ts = ca.DM((a0 + (done + np.arange(m)) * h)[None, :])
            res = accs[m](z, ts, CC, P, Si)
            z = res[0][:, -1]
            Ys.append(ca.reshape(res[1], len(idx), -1))
            if states:
                Xs.append(ca.reshape(res[2], nx, -1))
            done += m
        xa, rho_a = z[:nx], z[-1]
    Ys.append(yfun(sim.time[-1], xa, P, S[:, -1]))
    Xs.append(xa)
    outs = [ca.densify(ca.horzcat(*Xs))] if states else []
    outs += [ca.densify(ca.horzcat(*Ys)), rho_a]
    return ca.Function("closed_loop_etdrk4", [X0, P, S], outs), h


def _median_ms(fn, repeat: int = 7) -> float:
    """Median wall time of ``fn`` [ms] after a first call (the one that compiles)."""
    return 1e3 * _median_time(fn, repeat)[0]


def _metrics_of(reference, rows, Y):
    """The metrics of ``reference`` with its ``rows`` replaced by ``Y``."""
    from supercav_ctrl.runs.metrics import compute_metrics

    resp = copy.copy(reference)
    out = np.array(reference.outputs, copy=True)
    labels = list(reference.output_labels)
    for j, name in enumerate(rows):
        out[labels.index(name)] = Y[j]
    resp.y = out
    return compute_metrics(resp)


#: The speed issue's accuracy goal: every metric within 1e-4 relative, chattering within 5 %.
_ALLOWED = {"chattering": 0.05}

#: Below these a metric is at rest (1 mm, 0.01 %, 1e-3 rad/s): its error is taken relative to
#: the floor, not to a value that is zero up to the integrator's tolerance.
_FLOORS = {"final_error": 1e-3, "steady_state_error": 1e-2, "overshoot": 1e-2,
           "chattering": 1e-3}

#: How the errors of :func:`_errors` against :func:`tight_cases` read, for the tables.
ERRORS_AGAINST_TIGHT = ("every metric against cvodes at rtol 1e-10 / atol 1e-12 (relative; a "
                        "metric at rest relative to its floor: final error 1 mm, steady-state "
                        "error and overshoot 0.01 %, chattering 1e-3 rad/s)")


def _errors(m, ref):
    return {k: abs(m[k] - ref[k]) / max(abs(ref[k]), _FLOORS.get(k, 1e-300))
            for k, v in ref.items()
            if isinstance(v, float) and math.isfinite(v) and isinstance(m.get(k), float)}


def tight_cases(names):
    """The reference cases: each built-in controller on each scenario of ``names`` (step,
    disturbance, payload), with its metrics by cvodes at rtol 1e-10 / atol 1e-12 -- the
    converged solution a method is held to.  Yields ``(controller, loop, scenario name,
    scenario, metrics)``."""
    import supercav_ctrl as sc
    from supercav_ctrl import scenarios
    from supercav_ctrl.runs.metrics import compute_metrics

    make = {"step": scenarios.step, "disturbance": scenarios.disturbance,
            "payload": lambda: scenarios.mass_change(2)}
    for cname in ("afosmc", "stwsmc", "state_feedback"):
        loop = sc.closed_loop(getattr(sc, cname)())
        for sname in names:
            scen = make[sname]()
            yield cname, loop, sname, scen, compute_metrics(
                sc.simulate(loop, scen, engine="casadi", rtol=1e-10, atol=1e-12))


def main() -> None:
    import supercav_ctrl as sc
    from supercav_ctrl.engine.runner import BufferedCall, jit_options
    from supercav_ctrl.engine.simulator import Simulator
    from supercav_ctrl.runs.metrics import METRIC_ROWS

    started = time.strftime("%Y-%m-%d %H:%M")
    load = os.getloadavg()[0]
    rows = []
    for cname, loop, sname, scen, tight in tight_cases(("step", "disturbance")):
        reference = sc.simulate(loop, scen, engine="casadi")
        sim = Simulator(loop, scen, jit=True)
        p, x0, S = sim.pack(), loop.initial_state(), sim.inputs(scen)[0]
        runner = sim.runner(METRIC_ROWS)

        def cvodes(runner=runner, x0=x0, p=p, S=S):
            return runner.run(x0[None], p[None], [[S]])[0][0]
        tighter = Simulator(loop, scen, jit=True, atol=1e-8).runner(METRIC_ROWS)

        def cvodes_atol(runner=tighter, x0=x0, p=p, S=S):
            return runner.run(x0[None], p[None], [[S]])[0][0]
        cases = [("cvodes rtol = atol = 1e-6 (default)", cvodes, None),
                 ("cvodes rtol 1e-6, atol 1e-8", cvodes_atol, None)]
        for atol in (1e-6, 1e-8):  # the engine's own BDF in C (integrator="ndf")
            own = Simulator(loop, scen, atol=atol, integrator="ndf").runner(METRIC_ROWS)
            cases.append((f"ndf rtol 1e-6, atol {atol:g}",
                           lambda own=own, x0=x0, p=p, S=S:
                           own.run(x0[None], p[None], [[S]])[0][0], None))
        for k in (1, 2):
            fn, _h = build_etdrk4(sim, METRIC_ROWS, False, k, jit_options())
            call = BufferedCall(fn)
            cases.append((f"ETDRK4 h = {k} ms", lambda call=call, x0=x0, p=p, S=S:
                          call(x0, p, S)[0], call))
        for label, run, call in cases:
            err = _errors(_metrics_of(reference, METRIC_ROWS, run()), tight)
            worst = sorted(err.items(), key=lambda kv: -kv[1])
            rho = None if call is None else float(np.asarray(call(x0, p, S)[1]).ravel()[0])
            rows.append({"controller": cname, "scenario": sname, "method": label,
                         "run_ms": _median_ms(run), "h_rho_max": rho,
                         "worst": worst[:3], "iae": err.get("iae"),
                         "n_metrics_over_1e-4": sum(v > _ALLOWED.get(k, 1e-4)
                                                    for k, v in err.items())})
            print(rows[-1], flush=True)
    OUT.mkdir(exist_ok=True)
    (OUT / "fixed_step.json").write_text(json.dumps(
        {"started": started, "load": load, "rows": rows}, indent=2) + "\n")
    lines = [f"Generated by `python benchmarks/fixed_step.py` on {started} (load average "
             f"{load:.2f} at the start): {ERRORS_AGAINST_TIGHT}; all compiled to C, medians "
             "side by side in one run.", "",
             "| controller | scenario | method | run [ms] | IAE rel. error | metrics off by more "
             "than 1e-4 (chattering 5 %) | worst three (rel. error) | largest h·rho |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        worst = ", ".join(f"{k} {v:.1e}" for k, v in r["worst"])
        rho = "" if r["h_rho_max"] is None else f"{r['h_rho_max']:.3g}"
        lines.append(f"| {r['controller']} | {r['scenario']} | {r['method']} | "
                     f"{r['run_ms']:.1f} | {r['iae']:.1e} | {r['n_metrics_over_1e-4']} | "
                     f"{worst} | {rho} |")
    (OUT / "fixed_step.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
