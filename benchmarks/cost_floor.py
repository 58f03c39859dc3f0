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

And the budget of the speed goals (docs/engine.md, *Speed*), in the same run: the
interconnected python-control run (median of three), what 300x of it allows one engine run,
and what ``simulate(..., engine="casadi", jit=True)`` spends -- cvodes with the 1-ms record,
the output map of all outputs, the rest (packing, checks, the response object); and the
best cold 1,000-point sweep these costs permit on two cores (a perfect 2x, the compilation
measured with an empty disk cache).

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


def _states_call(sim, S):
    """cvodes alone: the compiled segment chain's states on the grid, as a buffered call of
    ``(x0, p, S)``."""
    import casadi as ca

    from supercav_ctrl.engine.runner import BufferedCall

    X0, P, SS = ca.MX.sym("x0", sim.nx), ca.MX.sym("p", sim.np), ca.MX.sym("s", *S.shape)
    X = ca.densify(ca.horzcat(*[Xk for Xk, _t, _p in sim.chain(X0, P, SS)]))
    return BufferedCall(ca.Function("states", [X0, P, SS], [X]))


def _median_ms(fn, repeat: int = 9) -> float:
    """Median wall time of ``fn`` [ms] after a first call (the one that compiles)."""
    return 1e3 * _median_time(fn, repeat)[0]


def _cvodes_rows(sc, scenarios, loop):
    import casadi as ca

    import supercav_ctrl.engine.simulator as simulator
    from supercav_ctrl.engine.runner import BufferedCall
    from supercav_ctrl.runs.metrics import METRIC_ROWS, iae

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
        fx = _states_call(sim_dt, S)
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


#: Runs of the interconnected python-control loop whose median is the budget's baseline.
PC_REPEAT = 3


def _budget(sc, scenarios, loop, cv) -> dict:
    """The goals' budget against what a compiled run spends (see the module docstring)."""
    import statistics
    import tempfile

    from supercav_ctrl.engine import simulator
    from supercav_ctrl.engine.runner import BufferedCall
    from supercav_ctrl.runs.metrics import METRIC_ROWS

    scen = scenarios.step()
    pc = []
    for _ in range(PC_REPEAT):
        t0 = time.perf_counter()
        sc.simulate(loop, scen)
        pc.append(time.perf_counter() - t0)
    t_pc = statistics.median(pc)
    saved = os.environ.get("SUPERCAV_CTRL_CACHE")
    with tempfile.TemporaryDirectory() as tmp:  # an empty cache: the compilation is timed
        os.environ["SUPERCAV_CTRL_CACHE"] = tmp
        try:
            simulator._SIMULATORS.clear()
            sim = simulator.Simulator(loop, scen, jit=True)
            sim.runner(METRIC_ROWS)
            compile_s = sim.compile_time
            simulator._SIMULATORS.clear()
            sim = simulator.get_simulator(loop, scen, jit=True)
            runner = sim.runner(states=True)
            x0, p, inp = loop.initial_state(), sim.pack(), [sim.inputs(scen)]
            S = inp[0][0]
            fx = _states_call(sim, S)
            ycall = BufferedCall(sim._output_map(list(range(len(sim.rows))), sim.time.size))
            Xn = np.asarray(fx(x0, p, S))
            parts = {"simulate": partial(sc.simulate, loop, scen, engine="casadi", jit=True),
                     "runner": partial(runner.run, x0[None], p[None], inp),
                     "cvodes": partial(fx, x0, p, S),
                     "outputs": partial(ycall, sim.time[None, :], Xn,
                                        np.concatenate([p, S[:, 0]]))}
            times = {k: [] for k in parts}
            for fn in parts.values():
                fn()  # the first call compiles
            for _ in range(15):  # the parts alternate, so a busy moment hits them all
                for k, fn in parts.items():
                    t0 = time.perf_counter()
                    fn()
                    times[k].append(time.perf_counter() - t0)
            sim_ms, runner_ms, cvodes_ms, ymap_ms = (1e3 * statistics.median(times[k])
                                                     for k in parts)
        finally:
            if saved is None:
                os.environ.pop("SUPERCAV_CTRL_CACHE", None)
            else:
                os.environ["SUPERCAV_CTRL_CACHE"] = saved
    point_ms = cv[0]["ms"]  # one sweep point: metric outputs only
    best_sweep_s = 1000 * point_ms / 1e3 / 2 + compile_s
    return {"python_control_s": t_pc, "python_control_runs_s": pc,
            "budget_300x_ms": 1e3 * t_pc / 300, "simulate_ms": sim_ms, "runner_ms": runner_ms,
            "cvodes_1ms_record_ms": cvodes_ms, "output_map_all_ms": ymap_ms,
            "outputs": len(sim.rows), "rest_ms": sim_ms - runner_ms,
            "sweep_point_ms": point_ms, "compile_s": compile_s,
            "best_sweep_s": best_sweep_s, "best_sweep_ratio": 1000 * t_pc / best_sweep_s,
            "budget_400x_sweep_s": 1000 * t_pc / 400}


def _budget_lines(b: dict) -> list[str]:
    return [
        "", "The speed goals' budget, measured in this run (the interconnected python-control "
        f"AFOSMC: median of {len(b['python_control_runs_s'])} runs, "
        + ", ".join(f"{t:.2f}" for t in b["python_control_runs_s"]) + " s; the parts of the "
        "engine's run alternate, 15 rounds, medians; a part timed alone runs on cold caches, "
        "so the parts add up to more than the whole):", "",
        "| what | time | against python-control |", "|---|---|---|",
        f"| python-control interconnection | {b['python_control_s']:.2f} s | 1x |",
        f"| goal 1: one run at 300x allows | {b['budget_300x_ms']:.2f} ms | 300x |",
        f"| `simulate(loop, step, engine=\"casadi\", jit=True)` | {b['simulate_ms']:.2f} ms | "
        f"{1e3 * b['python_control_s'] / b['simulate_ms']:.0f}x |",
        f"| of which the compiled call (states and all {b['outputs']} outputs) | "
        f"{b['runner_ms']:.2f} ms | |",
        f"| of which the rest (packing, checks, the response object) | {b['rest_ms']:.2f} ms | |",
        f"| cvodes alone, states on the 1-ms grid | {b['cvodes_1ms_record_ms']:.2f} ms | "
        f"{1e3 * b['python_control_s'] / b['cvodes_1ms_record_ms']:.0f}x |",
        f"| the output map alone, all {b['outputs']} outputs on 10,001 points | "
        f"{b['output_map_all_ms']:.2f} ms | |",
        f"| what 300x leaves beside cvodes alone | "
        f"{b['budget_300x_ms'] - b['cvodes_1ms_record_ms']:.2f} ms | |",
        f"| goal 2: a cold 1,000-point sweep at 400x allows | {b['budget_400x_sweep_s']:.2f} s "
        "| 400x |",
        f"| the best cold sweep on 2 cores: 1,000 points x {b['sweep_point_ms']:.2f} ms (the "
        f"run alone; metrics, checks and workers free) / 2 + {b['compile_s']:.2f} s "
        f"compiling | {b['best_sweep_s']:.2f} s | {b['best_sweep_ratio']:.0f}x |"]


def _compiled_system_rows(sc, scenarios):
    import casadi as ca
    import control as ct
    import scipy.sparse as sparse

    from supercav_ctrl.engine.pcsystem import compiled_system, scenario_signals
    from supercav_ctrl.loop import simulate as loop_simulate
    from supercav_ctrl.runs.metrics import compute_metrics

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
    budget = _budget(sc, scenarios, loop, cv)
    pc = _compiled_system_rows(sc, scenarios)
    OUT.mkdir(exist_ok=True)
    (OUT / "cost_floor.json").write_text(json.dumps(
        {"started": started, "load": load, "cvodes": cv, "budget": budget,
         "compiled_system": pc}, indent=2) + "\n")
    lines = [f"Generated by `python benchmarks/cost_floor.py` on {started} (load average "
             f"{load:.2f} at the start): the default AFOSMC on the raw 10-s 3 m step, compiled to "
             "C, cvodes at the engine's default rtol = atol = 1e-6 unless stated; medians of 9 "
             "runs after the first, side by side in one run.", "",
             "| what | median [ms] | IAE |", "|---|---|---|"]
    lines += [f"| {r['what']} | {r['ms']:.2f} | "
              + ("" if r["iae"] is None else f"{r['iae']:.7f}") + " |" for r in cv]
    lines += _budget_lines(budget)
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
