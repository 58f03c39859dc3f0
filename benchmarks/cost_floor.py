"""Where one compiled engine run spends its time: the cost floor of the cvodes path, measured.

The default AFOSMC on the raw 10-s 3 m step (72 states, modal Oustaloup bank), compiled
to C, taken apart side by side in one run:

* the whole run as sweeps and ``simulate`` use it (metric outputs on the 1-ms grid);
* cvodes alone, states on the 1-ms, 10-ms and 100-ms grid (the integration against the
  per-recorded-point work of casadi's integrator);
* the output map alone on 10,001 points;
* cvodes' linear solver and Newton scheme (csparse, lapacklu, qr; GMRES; max order 3);
* the compiled python-control system (``engine="python-control-compiled"``) on the
  interconnection's solver call (BDF, 1e-6) with scipy's finite-difference Jacobian and
  with the exact sparse Jacobian, for the AFOSMC and the STWSMC (right-hand side calls
  and time), against the interconnection; and the time its
  compiled functions take (calls x the cost of one call, timed alone), which bounds what
  any faster right-hand side could give: the rest is scipy's BDF and python-control's
  wrappers, the same for every system.

Writes ``benchmarks/results/cost_floor.md`` and ``.json``.  Usage:
``python benchmarks/cost_floor.py``.
"""

from __future__ import annotations

import json
import os
import time
import timeit
from functools import partial
from pathlib import Path

import numpy as np
from run import _median_time  # benchmarks/ is the script's directory

OUT = Path(__file__).resolve().parent / "results"

#: The interconnection's own solver call, which this analysis of the compiled system is
#: about (the compiled engine's default, LSODA at 1e-8: ``benchmarks/compiled_solver.py``).
BDF_CALL = {"method": "BDF", "rtol": 1e-6, "atol": 1e-6}


def _median_ms(fn, repeat: int = 9) -> float:
    """Median wall time of ``fn`` [ms] after a first call (the one that compiles)."""
    return 1e3 * _median_time(fn, repeat)[0]


def _cvodes_rows(sc, scenarios, loop):
    import casadi as ca

    import supercav_ctrl.engine.simulator as simulator
    from supercav_ctrl.engine.runner import BufferedCall
    from supercav_ctrl.studies.batch import METRIC_ROWS
    from supercav_ctrl.studies.metrics import iae

    rows = []
    x0 = loop.initial_state()

    def run_of(sim, scen):
        runner = sim.runner(METRIC_ROWS)
        p, inp = sim.pack(), [sim.inputs(scen)]
        zi = METRIC_ROWS.index("z")

        def run():
            return runner.run(x0[None], p[None], inp)[0][0]
        return run, (lambda: iae(sim.time, run()[zi] - 3.0))

    scen = scenarios.step()
    sim = simulator.Simulator(loop, scen, jit=True)
    run, iae_of = run_of(sim, scen)
    rows.append({"what": "whole run: cvodes, metric outputs on the 1-ms grid (10,001 points)",
                 "ms": _median_ms(run), "iae": iae_of()})
    for dt in (1e-3, 1e-2, 1e-1):
        sc_dt = scenarios.step(output_dt=dt)
        sim_dt = simulator.Simulator(loop, sc_dt, jit=True)
        S = sim_dt.inputs(sc_dt)[0]
        X0, P, SS = ca.MX.sym("x0", sim_dt.nx), ca.MX.sym("p", sim_dt.np), ca.MX.sym("s", *S.shape)
        chain = sim_dt.chain(X0, P, SS)
        fx = BufferedCall(ca.Function(
            "states", [X0, P, SS], [ca.densify(ca.horzcat(*[X for X, _t, _p in chain]))]))
        p = sim_dt.pack()
        rows.append({"what": f"cvodes alone, states on a {dt * 1e3:g}-ms grid "
                             f"({sim_dt.time.size:,} points)",
                     "ms": _median_ms(partial(fx, x0, p, S)), "iae": None})
        if dt == 1e-3:
            X = np.asarray(fx(x0, p, S))
            idx = [sim.rows.index(r) for r in METRIC_ROWS]
            ymap = sim._output_map(idx, sim.time.size)
            T = sim.time[None, :]
            Pd = np.concatenate([p, S[:, 0]])
            ycall = BufferedCall(ymap)
            rows.append({"what": "output map alone, 10,001 points",
                         "ms": _median_ms(partial(ycall, T, X, Pd)), "iae": None})
    # the linear algebra inside cvodes
    real_integrator = ca.integrator
    extra: dict = {}

    def integrator(name, solver, dae, a, tout, opts):
        return real_integrator(name, solver, dae, a, tout, {**opts, **extra})

    simulator.ca = ca
    ca.integrator = integrator
    try:
        for label, ls, ex in (("linear solver lapacklu (dense LU)", "lapacklu", {}),
                              ("linear solver qr", "qr", {}),
                              ("Newton scheme GMRES", "csparse",
                               {"newton_scheme": "gmres"}),
                              ("BDF order at most 3", "csparse", {"max_order": 3})):
            extra.clear()
            extra.update(ex)
            sim_ls = simulator.Simulator(loop, scen, linear_solver=ls, jit=True)
            run, iae_of = run_of(sim_ls, scen)
            rows.append({"what": f"whole run, {label}", "ms": _median_ms(run), "iae": iae_of()})
    finally:
        ca.integrator = real_integrator
    return rows


def _compiled_system_rows(sc, scenarios):
    import casadi as ca
    import control as ct
    import scipy.sparse as sparse

    from supercav_ctrl.engine.pcsystem import compiled_system, scenario_signals
    from supercav_ctrl.loop import simulate as loop_simulate
    from supercav_ctrl.studies.metrics import compute_metrics

    scen = scenarios.step()
    rows = []
    real = ct.input_output_response
    for name in ("afosmc", "stwsmc"):
        loop = sc.closed_loop(getattr(sc, name)())
        t0 = time.perf_counter()
        sc.simulate(loop, scen)
        t_ref = time.perf_counter() - t0
        t0 = time.perf_counter()
        plain = sc.simulate(loop, scen, engine="python-control-compiled", **BDF_CALL)
        t_plain = time.perf_counter() - t0
        system = compiled_system(loop, scen)
        xs = np.array(plain.states[:, plain.states.shape[1] // 2])
        rhs_us = 1e6 * min(timeit.repeat(lambda s=system, x=xs: s._rhs(1.0, x, np.zeros(0)),
                                         number=5000, repeat=5)) / 5000
        out_us = 1e6 * min(timeit.repeat(lambda s=system, x=xs: s._out(1.0, x, np.zeros(0)),
                                         number=5000, repeat=5)) / 5000
        own_s = 1e-6 * (plain.numerics["rhs_calls"] * rhs_us + plain.time.size * out_us)
        c = system.compiled
        t, x = ca.SX.sym("t"), ca.SX.sym("x", c.nx)
        r = scenario_signals(c, loop, scen, t)
        xdot = c.update(t, x, r, ca.DM(c.pack(loop)))
        J = ca.Function("loop_jacobian", [t, x], [ca.jacobian(xdot, x)])

        def jac(tt, xx, J=J):
            return sparse.csc_matrix(J(tt, xx).sparse())

        def with_jac(*args, solve_ivp_kwargs=None, **kw):
            return real(*args, solve_ivp_kwargs={**solve_ivp_kwargs, "jac": jac}, **kw)

        loop_simulate.ct.input_output_response = with_jac
        try:
            t0 = time.perf_counter()
            exact = sc.simulate(loop, scen, engine="python-control-compiled", **BDF_CALL)
            t_exact = time.perf_counter() - t0
        finally:
            loop_simulate.ct.input_output_response = real
        m0, m1 = compute_metrics(plain), compute_metrics(exact)
        rows.append({"controller": name, "nnz_jacobian": J.sparsity_out(0).nnz(), "nx": c.nx,
                     "interconnection_s": t_ref, "rhs_us": rhs_us, "out_us": out_us,
                     "own_s": own_s, "fd_s": t_plain, "fd_rhs_calls": plain.numerics["rhs_calls"],
                     "exact_s": t_exact, "exact_rhs_calls": exact.numerics["rhs_calls"],
                     "iae_rel_diff": abs(m1["iae"] / m0["iae"] - 1),
                     "chattering_rel_diff": abs(m1["chattering"] / m0["chattering"] - 1)})
    return rows


def main() -> None:
    import supercav_ctrl as sc
    from supercav_ctrl import scenarios

    loop = sc.closed_loop(sc.afosmc())
    started = time.strftime("%Y-%m-%d %H:%M")
    load = os.getloadavg()[0]
    cv = _cvodes_rows(sc, scenarios, loop)
    pc = _compiled_system_rows(sc, scenarios)
    OUT.mkdir(exist_ok=True)
    (OUT / "cost_floor.json").write_text(json.dumps(
        {"started": started, "load": load, "cvodes": cv, "compiled_system": pc}, indent=2) + "\n")
    lines = [f"Generated by `python benchmarks/cost_floor.py` on {started} (load average "
             f"{load:.2f} at the start): the default AFOSMC on the raw 10-s 3 m step, compiled to "
             "C, cvodes at the engine's default rtol = atol = 1e-6 unless stated; medians of 9 "
             "runs after the first, side by side in one run.", "",
             "| what | median [ms] | IAE |", "|---|---|---|"]
    lines += [f"| {r['what']} | {r['ms']:.2f} | "
              + ("" if r["iae"] is None else f"{r['iae']:.7f}") + " |" for r in cv]
    lines += ["", "The compiled python-control system with the interconnection's call (scipy "
              "BDF, rtol = atol = 1e-6) with scipy's finite-difference Jacobian and with the "
              "exact sparse one (the compiled engine's default, LSODA at 1e-8 with the exact "
              "Jacobian: `benchmarks/results/compiled_solver.md`):", "",
              "| controller | states | Jacobian nonzeros | finite differences [s] | RHS calls | "
              "exact Jacobian [s] | RHS calls | IAE rel. diff. | chattering rel. diff. |",
              "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['controller']} | {r['nx']} | {r['nnz_jacobian']} | {r['fd_s']:.2f} | "
              f"{r['fd_rhs_calls']:,} | {r['exact_s']:.2f} | {r['exact_rhs_calls']:,} | "
              f"{r['iae_rel_diff']:.1e} | {r['chattering_rel_diff']:.1e} |" for r in pc]
    lines += ["", "What a faster right-hand side could give at most: the compiled system's own "
              "functions (right-hand side and output calls x one call's cost, timed alone) "
              "against the rest of the run (scipy's BDF and python-control's wrappers, the "
              "same whatever evaluates the right-hand side):", "",
              "| controller | interconnection [s] | compiled system [s] | ratio | one RHS call "
              "[µs] | one output call [µs] | its functions [s] | the rest [s] | ratio with "
              "its functions free |", "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['controller']} | {r['interconnection_s']:.2f} | {r['fd_s']:.2f} | "
              f"{r['interconnection_s'] / r['fd_s']:.1f}x | {r['rhs_us']:.1f} | "
              f"{r['out_us']:.1f} | {r['own_s']:.2f} | {r['fd_s'] - r['own_s']:.2f} | "
              f"{r['interconnection_s'] / (r['fd_s'] - r['own_s']):.1f}x |" for r in pc]
    (OUT / "cost_floor.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
