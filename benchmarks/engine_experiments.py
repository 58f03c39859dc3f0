"""The experiments ``docs/engine.md`` quotes, run on the casadi engine.

Run ``python benchmarks/engine_experiments.py``; writes
``benchmarks/results/engine_experiments.{json,md}`` and the figures of the
beta sweep (``benchmarks/results/beta_sweep/``):

0. agreement of the two engines on every scenario and controller (IAE, ISE,
   final depth);
1. the paper's Fig. 5 experiment on our model: the AFOSMC (paper gains) on the
   raw 3 m step for beta = 0.01 ... 0.5 (25 values), each point re-checked
   against the python-control path for five of them;
2. the tuned AFOSMC: ``tune`` on the step (IAE, free beta, lambda1, lambda2,
   eta1, eta2, overshoot <= 2 %), reported beside the paper's gains on the
   step, mass-change (seed 0) and disturbance (200 N) scenarios with both engines.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

OUT = Path(__file__).resolve().parent / "results"

CHECKED_BETAS = (0.01, 0.05, 0.1, 0.2, 0.3)


AGREEMENT = (("step", None), ("mass_change", 0), ("mass_change", 7), ("disturbance", 200.0),
             ("disturbance", -800.0))


def agreement() -> list[dict]:
    import supercav_ctrl as sc
    from supercav_ctrl import closed_loop, scenarios, simulate
    from supercav_ctrl.runs.metrics import compute_metrics

    rows = []
    for kind in ("afosmc", "stwsmc", "state_feedback"):
        loop = closed_loop(getattr(sc, kind)())
        for name, arg in AGREEMENT:
            scen = (scenarios.step() if name == "step" else scenarios.mass_change(arg)
                    if name == "mass_change" else scenarios.disturbance(arg))
            t0 = time.perf_counter()
            a = simulate(loop, scen)
            t_pc = time.perf_counter() - t0
            b = simulate(loop, scen, engine="casadi")
            ma, mb = compute_metrics(a), compute_metrics(b)
            rows.append({"controller": kind.replace("_", "-"), "scenario": name, "arg": arg,
                         "iae_python_control": ma["iae"], "iae_casadi": mb["iae"],
                         "iae_rel": abs(mb["iae"] / ma["iae"] - 1),
                         "ise_rel": abs(mb["ise"] / ma["ise"] - 1),
                         "final_depth_diff_mm": abs(a.outputs[0, -1] - b.outputs[0, -1]) * 1e3,
                         "python_control_s": t_pc, "casadi_s": b.numerics["wall_time"]})
    return rows


def beta_sweep() -> dict:
    import supercav_ctrl as sc
    from supercav_ctrl import closed_loop, scenarios, simulate
    from supercav_ctrl.runs.metrics import compute_metrics
    from supercav_ctrl.studies.sweep import parse_grid, sweep

    name, betas = parse_grid("beta=0.01:0.5:25")
    betas = sorted(set(betas) | set(CHECKED_BETAS))
    t0 = time.perf_counter()
    import shutil

    shutil.rmtree(OUT / "beta_sweep", ignore_errors=True)  # this run's results, not a resume
    table = sweep("afosmc", "step", {name: betas}, out=OUT / "beta_sweep", progress=False)
    wall = time.perf_counter() - t0
    rows = [{k: r[k] for k in ("beta", "iae", "ise", "overshoot", "rise_time",
                               "settling_time", "time_saturated", "status")} for r in table]
    checks = []
    for beta in CHECKED_BETAS:
        loop = closed_loop(sc.afosmc(beta=beta))
        m = compute_metrics(simulate(loop, scenarios.step()))
        row = next(r for r in rows if r["beta"] == beta)
        checks.append({"beta": beta, "iae_python_control": m["iae"], "iae_casadi": row["iae"],
                       "overshoot_python_control": m["overshoot"],
                       "overshoot_casadi": row["overshoot"]})
    return {"rows": rows, "checks": checks, "wall_s": wall}


def tuned() -> dict:
    from supercav_ctrl.report.tune import write_result
    from supercav_ctrl.studies.tune import tune

    result = tune("afosmc", "step", objective="iae",
                  free=("beta", "lambda1", "lambda2", "eta1", "eta2"),
                  constraints=["overshoot<=2"], seed=0, maxiter=25, popsize=8,
                  report_scenarios=("step", "mass_change", "disturbance"), progress=False)
    write_result(result, OUT / "tuned_afosmc")
    return {"best": result.best, "start": result.start, "message": result.message,
            "evaluations": result.evaluations, "wall_s": result.wall_time,
            "feasible": result.feasible, "report": result.report,
            "constraints": list(result.constraints), "bounds": result.bounds}


def markdown(data: dict) -> str:
    lines = ["# Experiments on the casadi engine (quoted in docs/engine.md)", "",
             f"Run {data['date']}; `python benchmarks/engine_experiments.py`.", "",
             "## Agreement with the python-control path (default settings, raw 3 m step)", "",
             "| controller | scenario | IAE python-control | IAE casadi | IAE rel. diff | "
             "ISE rel. diff | final depth diff [mm] |", "|---|---|---|---|---|---|---|"]
    for r in data["agreement"]:
        label = r["scenario"] + ("" if r["arg"] is None else f" ({r['arg']:g})")
        lines.append(f"| {r['controller']} | {label} | {r['iae_python_control']:.5f} | "
                     f"{r['iae_casadi']:.5f} | {r['iae_rel']:.1e} | {r['ise_rel']:.1e} | "
                     f"{r['final_depth_diff_mm']:.1e} |")
    lines += ["",
             "## Fig. 5: the AFOSMC (paper gains) on the raw 3 m step against beta", "",
             "| beta | IAE [m s] | ISE [m^2 s] | overshoot [%] | rise [s] | settling [s] | "
             "saturated [s] |", "|---|---|---|---|---|---|---|"]
    for r in data["beta"]["rows"]:
        if r["status"] != "ok":
            lines.append(f"| {r['beta']:.4g} | {r['status']} | | | | | |")
            continue
        lines.append(f"| {r['beta']:.4g} | {r['iae']:.4f} | {r['ise']:.4f} | "
                     f"{r['overshoot']:.2f} | {r['rise_time']:.3f} | {r['settling_time']:.3f} "
                     f"| {r['time_saturated']:.3f} |")
    lines += ["", f"Sweep wall time {data['beta']['wall_s']:.1f} s.  Re-checked on the "
              "python-control path:", "",
              "| beta | IAE python-control | IAE casadi | overshoot python-control | "
              "overshoot casadi |", "|---|---|---|---|---|"]
    for c in data["beta"]["checks"]:
        lines.append(f"| {c['beta']} | {c['iae_python_control']:.5f} | {c['iae_casadi']:.5f} | "
                     f"{c['overshoot_python_control']:.3f} | {c['overshoot_casadi']:.3f} |")
    t = data["tuned"]
    lines += ["", "## Tuned AFOSMC beside the paper's gains", "",
              f"`tune` on the step: IAE, constraints {', '.join(t['constraints'])}; "
              f"{t['message']}; {t['evaluations']} evaluations in {t['wall_s']:.0f} s.", "",
              "| gain | paper | tuned | search interval |", "|---|---|---|---|"]
    for k, v in t["best"].items():
        lo, hi = t["bounds"][k]
        lines.append(f"| {k} | {t['start'][k]:.4g} | {v:.4g} | [{lo:.4g}, {hi:.4g}] |")
    lines += ["", "| scenario | gains | engine | IAE | ISE | overshoot [%] | settling [s] | "
              "attenuation [%] |", "|---|---|---|---|---|---|---|---|"]
    for r in t["report"]:
        att = r["disturbance_attenuation"]
        lines.append(f"| {r['scenario']} | {r['gains']} | {r['engine']} | {r['iae']:.4f} | "
                     f"{r['ise']:.4f} | {r['overshoot']:.2f} | {r['settling_time']:.3f} | "
                     + (f"{att:.2f}" if att == att else "-") + " |")
    return "\n".join(lines) + "\n"


def main() -> int:
    data = {"date": time.strftime("%Y-%m-%d %H:%M")}
    data["agreement"] = agreement()
    print("agreement done", flush=True)
    data["beta"] = beta_sweep()
    print("beta sweep done", flush=True)
    data["tuned"] = tuned()
    from supercav_ctrl.runs.files import json_safe

    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "engine_experiments.json").write_text(json.dumps(json_safe(data), indent=2) + "\n")
    (OUT / "engine_experiments.md").write_text(markdown(data))
    print(markdown(data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
