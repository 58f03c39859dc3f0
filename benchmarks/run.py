"""Benchmarks of the casadi engine against the python-control path, measured side by side.

Run ``python benchmarks/run.py`` (``--quick`` for a smaller version); writes
``benchmarks/results/engine.json`` and ``benchmarks/results/engine.md``:

1. one 10-s scenario (AFOSMC and STWSMC, raw 3 m step) through python-control
   and through the engine (compile time apart, then the median of repeated
   runs; with and without compiling the engine to C), and their ratio;
2. sweep throughput (simulations per second) for 1, 10, 100 and 1,000 points
   of the 10-s step, with 1 and 2 threads, and 2 processes / 2 Dask workers;
3. cost against the Oustaloup order N = 3, 5, 7, 10 (both engines, IAE too);
4. peak memory (RSS) of a 1,000-point sweep, against an idle process.

The machine is shared with other work: the load average before and after each
part is recorded with the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

OUT = Path(__file__).resolve().parent / "results"


def _machine() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import casadi
    import control
    import numpy

    return {"platform": platform.platform(), "cpu": cpu, "cores": os.cpu_count(),
            "python": platform.python_version(), "casadi": casadi.__version__,
            "control": control.__version__, "numpy": numpy.__version__}


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def single_runs(repeat: int) -> list[dict]:
    import supercav_ctrl as sc
    from supercav_ctrl import closed_loop, scenarios, simulate
    from supercav_ctrl.studies.metrics import compute_metrics

    rows = []
    scen = scenarios.step()
    for kind in ("afosmc", "stwsmc"):
        loop = closed_loop(getattr(sc, kind)())
        load0 = _load()
        t0 = time.perf_counter()
        ref = simulate(loop, scen)
        t_pc = time.perf_counter() - t0
        iae_pc = compute_metrics(ref)["iae"]
        for jit in (False, True):
            first = time.perf_counter()
            resp = simulate(loop, scen, engine="casadi", jit=jit)
            first = time.perf_counter() - first
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                resp = simulate(loop, scen, engine="casadi", jit=jit)
                times.append(time.perf_counter() - t0)
            t_cas = statistics.median(times)
            rows.append({"controller": kind, "scenario": "step (10 s)", "jit": jit,
                         "python_control_s": t_pc, "python_control_rhs_calls":
                             ref.numerics.get("rhs_calls"),
                         "casadi_first_call_s": first, "casadi_s": t_cas,
                         "ratio": t_pc / t_cas, "iae_python_control": iae_pc,
                         "iae_casadi": compute_metrics(resp)["iae"], "load": [load0, _load()]})
            print(f"{kind} jit={jit}: python-control {t_pc:.2f} s, casadi {t_cas * 1e3:.1f} ms "
                  f"(first call {first:.2f} s): {t_pc / t_cas:.0f}x", flush=True)
    return rows


def _grid(n: int) -> dict:
    if n == 1:
        return {"beta": [0.05]}
    if n == 10:
        return {"beta": [0.01 + 0.049 * i for i in range(10)]}
    if n == 100:
        return {"beta": [0.01 + 0.049 * i / 10 for i in range(10)],
                "lambda1": [8.0 + 2.0 * i for i in range(10)]}
    return {"beta": [0.01 + 0.49 * i / 39 for i in range(40)],
            "lambda1": [8.0 + i for i in range(25)]}


def sweeps(sizes, jit_sizes) -> list[dict]:
    from supercav_ctrl import scenarios
    from supercav_ctrl.studies.sweep import sweep

    scen = scenarios.step()
    rows = []
    configs = [("threads", 1, "local"), ("threads", 2, "local"), ("processes", 2, "local"),
               ("threads", 2, "dask")]
    for n in sizes:
        for parallel, jobs, executor in configs:
            if executor == "dask" and n < 100:
                continue
            if parallel == "processes" and n < 10:
                continue
            for jit in ((False, True) if n in jit_sizes and parallel == "threads" else (False,)):
                load0 = _load()
                t0 = time.perf_counter()
                table = sweep("afosmc", scen, _grid(n), jobs=jobs, parallel=parallel,
                              executor=executor, progress=False, jit=jit)
                wall = time.perf_counter() - t0
                ok = sum(r["status"] == "ok" for r in table.rows)
                label = "dask workers" if executor == "dask" else parallel
                rows.append({"points": n, "parallel": label, "workers": jobs, "jit": jit,
                             "wall_s": wall, "sims_per_s": n / wall, "ok": ok,
                             "load": [load0, _load()]})
                print(f"{n:5d} points, {jobs} {label}, jit={jit}: {wall:.2f} s "
                      f"({n / wall:.1f}/s, {ok} ok)", flush=True)
    return rows


def oustaloup_orders(orders) -> list[dict]:
    import supercav_ctrl as sc
    from supercav_ctrl import closed_loop, scenarios, simulate
    from supercav_ctrl.studies.metrics import compute_metrics

    scen = scenarios.step()
    rows = []
    for N in orders:
        loop = closed_loop(sc.afosmc(oustaloup=sc.OustaloupSettings(N=N)))
        t0 = time.perf_counter()
        ref = simulate(loop, scen)
        t_pc = time.perf_counter() - t0
        t0 = time.perf_counter()
        simulate(loop, scen, engine="casadi")
        first = time.perf_counter() - t0
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            resp = simulate(loop, scen, engine="casadi")
            times.append(time.perf_counter() - t0)
        t_cas = statistics.median(times)
        rows.append({"N": N, "states": loop.nstates, "python_control_s": t_pc,
                     "casadi_first_call_s": first, "casadi_s": t_cas, "ratio": t_pc / t_cas,
                     "iae_python_control": compute_metrics(ref)["iae"],
                     "iae_casadi": compute_metrics(resp)["iae"],
                     "overshoot": compute_metrics(resp)["overshoot"], "load": _load()})
        print(f"N = {N}: {loop.nstates} states, python-control {t_pc:.2f} s, casadi "
              f"{t_cas * 1e3:.1f} ms, IAE {rows[-1]['iae_casadi']:.4f}", flush=True)
    return rows


_MEMORY_CHILD = """
import sys, time
from supercav_ctrl import scenarios
from supercav_ctrl.studies.sweep import sweep
sys.path.insert(0, {here!r})
from run import _grid
n = {n}
if n:
    t0 = time.perf_counter()
    sweep("afosmc", scenarios.step(), _grid(n), jobs=2, progress=False, out={out!r})
    wall = time.perf_counter() - t0
else:
    import supercav_ctrl.engine, casadi  # idle: the same imports
    wall = 0.0
# Peak resident set of this process image (VmHWM: ru_maxrss would include the RSS the
# parent had when it forked this child).
hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM")][0].split()[1]
print(hwm, wall)
"""


def memory(n: int) -> dict:
    here = str(Path(__file__).resolve().parent)
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, size in (("idle", 0), ("sweep", n)):
            code = _MEMORY_CHILD.format(here=here, n=size, out=str(Path(tmp) / "out"))
            out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                 check=True).stdout.split()
            res[f"{label}_peak_rss_mib"] = int(out[0]) / 1024
            if size:
                res["sweep_wall_s"] = float(out[1])
    res["points"] = n
    res["extra_mib"] = res["sweep_peak_rss_mib"] - res["idle_peak_rss_mib"]
    print(f"peak RSS: idle {res['idle_peak_rss_mib']:.0f} MiB, {n}-point sweep "
          f"{res['sweep_peak_rss_mib']:.0f} MiB", flush=True)
    return res


def markdown(data: dict) -> str:
    m = data["machine"]
    lines = [f"# Engine benchmarks ({data['date']})", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, {m['platform']}; Python {m['python']}, "
             f"casadi {m['casadi']}, python-control {m['control']}.  Load average at start "
             f"{data['load_start']} (the machine is shared; each row records its own).", "",
             "## One 10-s scenario (raw 3 m step), same run", "",
             "| controller | engine compiled to C | python-control [s] | casadi [ms] | "
             "casadi first call [s] | ratio | IAE python-control | IAE casadi |",
             "|---|---|---|---|---|---|---|---|"]
    for r in data["single"]:
        lines.append(f"| {r['controller']} | {'yes' if r['jit'] else 'no'} | "
                     f"{r['python_control_s']:.2f} | {r['casadi_s'] * 1e3:.1f} | "
                     f"{r['casadi_first_call_s']:.2f} | {r['ratio']:.0f}x | "
                     f"{r['iae_python_control']:.5f} | {r['iae_casadi']:.5f} |")
    lines += ["", "## Sweep throughput (AFOSMC, 10-s step; wall time includes compilation)", "",
              "| points | workers | how | compiled to C | wall [s] | simulations/s |",
              "|---|---|---|---|---|---|"]
    for r in data["sweeps"]:
        lines.append(f"| {r['points']} | {r['workers']} | {r['parallel']} | "
                     f"{'yes' if r['jit'] else 'no'} | {r['wall_s']:.2f} | "
                     f"{r['sims_per_s']:.1f} |")
    lines += ["", "## Cost against the Oustaloup order N (AFOSMC, 10-s step)", "",
              "| N | loop states | python-control [s] | casadi [ms] | ratio | IAE python-control "
              "| IAE casadi | overshoot [%] |", "|---|---|---|---|---|---|---|---|"]
    for r in data["orders"]:
        lines.append(f"| {r['N']} | {r['states']} | {r['python_control_s']:.2f} | "
                     f"{r['casadi_s'] * 1e3:.1f} | {r['ratio']:.0f}x | "
                     f"{r['iae_python_control']:.4f} | {r['iae_casadi']:.4f} | "
                     f"{r['overshoot']:.2f} |")
    mem = data["memory"]
    lines += ["", "## Peak memory", "",
              f"A {mem['points']}-point sweep (2 threads, writing sweep.csv and figures) peaked "
              f"at {mem['sweep_peak_rss_mib']:.0f} MiB resident, against "
              f"{mem['idle_peak_rss_mib']:.0f} MiB for a process that only imports the engine "
              f"(+{mem['extra_mib']:.0f} MiB); it took {mem['sweep_wall_s']:.1f} s.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a smoke run)")
    args = ap.parse_args(argv)
    data = {"date": time.strftime("%Y-%m-%d %H:%M"), "machine": _machine(),
            "load_start": _load()}
    t0 = time.perf_counter()
    data["single"] = single_runs(repeat=2 if args.quick else 5)
    sizes = (1, 10) if args.quick else (1, 10, 100, 1000)
    data["sweeps"] = sweeps(sizes, jit_sizes=() if args.quick else (1000,))
    data["orders"] = oustaloup_orders((3, 5) if args.quick else (3, 5, 7, 10))
    data["memory"] = memory(10 if args.quick else 1000)
    data["total_s"] = time.perf_counter() - t0
    OUT.mkdir(parents=True, exist_ok=True)
    suffix = "_quick" if args.quick else ""
    (OUT / f"engine{suffix}.json").write_text(json.dumps(data, indent=2) + "\n")
    (OUT / f"engine{suffix}.md").write_text(markdown(data))
    print(f"wrote {OUT / f'engine{suffix}.json'} and .md ({data['total_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
