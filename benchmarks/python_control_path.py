"""Wall time of each scenario through ``input_output_response``, and where it goes.

For every controller and scenario, one 10-s simulation on the python-control
path, split three ways by timing wrappers put around the callbacks:

* ``callbacks``: our block functions (control laws, vehicle equations,
  reference and environment signals) called from the right-hand side;
* ``interconnect``: python-control's evaluation of the interconnection around
  them inside the right-hand side (the fixed-point passes over the blocks,
  signal routing, reshapes);
* ``outputs``: the evaluation of the loop's outputs at the recorded times
  (after the integration, one interconnection pass per sample);
* ``solver``: the rest of ``solve_ivp`` (BDF steps, finite-difference
  Jacobians, linear algebra).

Run: ``python benchmarks/python_control_path.py`` (writes
``benchmarks/results/python_control_path.{json,md}``).  Timings on a shared
machine are noisy: compare the ratios within one run.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import control as ct

import supercav_ctrl as sc
from supercav_ctrl import closed_loop, make_controller, simulate

OUT = Path(__file__).resolve().parent / "results"


def _wrap(obj, attr, acc, state):
    fn = getattr(obj, attr)
    if fn is None:
        return

    def timed(*args):
        t0 = time.perf_counter()
        try:
            return fn(*args)
        finally:
            if state["in_rhs"]:
                acc[0] += time.perf_counter() - t0

    setattr(obj, attr, timed)


def measure(kind: str, scenario) -> dict:
    loop = closed_loop(make_controller(kind))
    cb = [0.0]
    state = {"in_rhs": False}
    for blk in loop.syslist:
        if isinstance(blk, ct.NonlinearIOSystem) and not isinstance(blk, ct.StateSpace):
            _wrap(blk, "updfcn", cb, state)
            _wrap(blk, "outfcn", cb, state)
    rhs_time, out_time = [0.0], [0.0]
    inner_rhs, inner_out = loop._rhs, loop._out

    def timed_rhs(t, x, u):
        state["in_rhs"] = True
        t0 = time.perf_counter()
        try:
            return inner_rhs(t, x, u)
        finally:
            rhs_time[0] += time.perf_counter() - t0
            state["in_rhs"] = False

    def timed_out(t, x, u):
        t0 = time.perf_counter()
        try:
            return inner_out(t, x, u)
        finally:
            if not state["in_rhs"]:
                out_time[0] += time.perf_counter() - t0

    loop._rhs, loop._out = timed_rhs, timed_out
    t0 = time.perf_counter()
    resp = simulate(loop, scenario)
    total = time.perf_counter() - t0
    return {
        "controller": kind, "scenario": scenario.name, "wall_time": total,
        "rhs_calls": resp.numerics["rhs_calls"], "rhs_time": rhs_time[0],
        "callbacks": cb[0], "interconnect": rhs_time[0] - cb[0], "outputs": out_time[0],
        "solver": total - rhs_time[0] - out_time[0],
        "us_per_rhs_call": 1e6 * rhs_time[0] / max(1, resp.numerics["rhs_calls"]),
    }


def main() -> None:
    OUT.mkdir(exist_ok=True)
    rows = []
    cases = [sc.scenarios.step(), sc.scenarios.mass_change(0), sc.scenarios.disturbance(200.0)]
    for kind in ("afosmc", "stwsmc", "state-feedback"):
        for s in cases:
            r = measure(kind, s)
            rows.append(r)
            print(f"{kind:<15}{s.name:<13}{r['wall_time']:7.2f} s  {r['rhs_calls']:7d} RHS "
                  f"{r['us_per_rhs_call']:6.0f} us/RHS  callbacks {r['callbacks']:.2f} s  "
                  f"interconnect {r['interconnect']:.2f} s  outputs {r['outputs']:.2f} s  "
                  f"solver {r['solver']:.2f} s", flush=True)
    meta = {"machine": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor(), "date": time.strftime("%Y-%m-%d")}
    (OUT / "python_control_path.json").write_text(json.dumps({"meta": meta, "rows": rows},
                                                             indent=2))
    lines = ["| controller | scenario | wall [s] | RHS calls | µs/RHS | callbacks [s] | "
             "interconnect [s] | outputs [s] | solver [s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['controller']} | {r['scenario']} | {r['wall_time']:.2f} | {r['rhs_calls']} | "
              f"{r['us_per_rhs_call']:.0f} | {r['callbacks']:.2f} | {r['interconnect']:.2f} | "
              f"{r['outputs']:.2f} | {r['solver']:.2f} |" for r in rows]
    (OUT / "python_control_path.md").write_text(
        f"Machine: {meta['machine']}, Python {meta['python']}, {meta['date']}\n\n"
        + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
