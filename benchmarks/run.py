"""Benchmarks of the engines against the python-control path, measured side by side.

Run ``python benchmarks/run.py`` (``--quick`` for a smaller version); writes
``benchmarks/results/engine.json`` and ``benchmarks/results/engine.md`` and
replaces the generated part of the speed section of ``docs/engine.md``:

1. one 10-s scenario (AFOSMC, STWSMC and state feedback, raw 3 m step) through
   the python-control interconnection, through python-control on the loop
   compiled into one system (``engine="python-control-compiled"``) and through
   the casadi engine (compile time apart, then the median of repeated runs): on its
   defaults (the engine's own BDF in C at atol 1e-8, where a C compiler exists), and
   cvodes with and without compiling to C and the own BDF at 0.2's atol 1e-6 beside
   them; and the ratios;
2. sweep throughput for 1, 10, 100 and 1,000 points of the 10-s step, with 1
   and 2 threads, 2 processes and 2 Dask workers, on the defaults (no integrator
   option) and with cvodes, and the ratio to one python-control run per point
   (wall time including compilation);
3. the fixed overhead: importing the toolbox, compiling, writing figures; and
   both paths on seeded points of the 1,000-point sweep's grid (what a point
   of the sweep costs each);
4. cost against the Oustaloup order N = 3, 5, 7, 10 (both engines, IAE too);
5. peak memory (RSS) of a 1,000-point sweep, against an idle process.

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


def _median_time(fn, repeat):
    fn()  # the first call compiles
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


#: Runs of each python-control path per controller in :func:`single_runs` (their median is
#: the baseline of every ratio).
PC_REPEAT = 3

#: The engine's runs of :func:`single_runs`: its defaults (what ``simulate(loop, scenario,
#: engine="casadi")`` does), and 0.2's choices beside them (cvodes at atol 1e-6, its default
#: then, interpreted and compiled to C; the own BDF at that tolerance).
VARIANTS = (("default", {}),
            ("cvodes", {"integrator": "cvodes", "atol": 1e-6}),
            ("cvodes_jit", {"integrator": "cvodes", "atol": 1e-6, "jit": True}),
            ("ndf_1e6", {"integrator": "ndf", "atol": 1e-6}))


def single_runs(repeat: int) -> list[dict]:
    import supercav_ctrl as sc
    from supercav_ctrl import closed_loop, scenarios, simulate
    from supercav_ctrl.runs.metrics import compute_metrics

    rows = []
    scen = scenarios.step()
    for kind in ("afosmc", "stwsmc", "state-feedback"):
        loop = closed_loop(sc.make_controller(kind))
        load0 = _load()
        # The baseline of every ratio: the median of PC_REPEAT runs of each python-control
        # path, alternating (one run of 2-4 s varies by up to 40 % on a shared machine).
        pc_times, pcc_times = [], []
        for _ in range(PC_REPEAT):
            t0 = time.perf_counter()
            ref = simulate(loop, scen)
            pc_times.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            comp = simulate(loop, scen, engine="python-control-compiled")
            pcc_times.append(time.perf_counter() - t0)
        t_pc, t_pcc = statistics.median(pc_times), statistics.median(pcc_times)
        iae_pc = compute_metrics(ref)["iae"]
        row = {"controller": kind, "scenario": "step (10 s)", "python_control_s": t_pc,
               "python_control_runs_s": pc_times, "python_control_compiled_runs_s": pcc_times,
               "python_control_rhs_calls": ref.numerics.get("rhs_calls"),
               "python_control_compiled_s": t_pcc, "compiled_ratio": t_pc / t_pcc,
               "iae_python_control": iae_pc,
               "iae_python_control_compiled": compute_metrics(comp)["iae"]}
        for key, opts in VARIANTS:
            first = time.perf_counter()
            simulate(loop, scen, engine="casadi", **opts)
            first = time.perf_counter() - first
            t_cas, resp = _median_time(lambda opts=opts, loop=loop: simulate(
                loop, scen, engine="casadi", **opts), repeat)
            row.update({f"{key}_first_call_s": first, f"{key}_s": t_cas,
                        f"{key}_ratio": t_pc / t_cas,
                        f"iae_{key}": compute_metrics(resp)["iae"]})
        row["load"] = [load0, _load()]
        rows.append(row)
        print(f"{kind}: python-control {t_pc:.2f} s, compiled system {t_pcc:.3f} s "
              f"({row['compiled_ratio']:.1f}x), "
              + ", ".join(f"{key} {row[f'{key}_s'] * 1e3:.1f} ms ({row[f'{key}_ratio']:.0f}x)"
                          for key, _ in VARIANTS), flush=True)
    return rows


def overhead() -> dict:
    """Fixed costs: importing the toolbox, compiling the AFOSMC loop, writing sweep figures."""
    code = ("import time; t0 = time.perf_counter(); import supercav_ctrl; "
            "print(time.perf_counter() - t0)")
    imp = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                check=True).stdout) for _ in range(3)]
    import supercav_ctrl as sc
    from supercav_ctrl import scenarios
    from supercav_ctrl.engine import Simulator
    from supercav_ctrl.report.study_figures import sweep_figures
    from supercav_ctrl.studies.sweep import sweep

    loop = sc.closed_loop(sc.afosmc())
    res = {"import_s": statistics.median(imp)}
    for key in ("compile_s", "compile_jit_s", "load_jit_s"):  # the last: from the disk cache
        t0 = time.perf_counter()
        Simulator(loop, scenarios.step(), integrator="cvodes",
                  jit=key != "compile_s").runner()
        res[key] = time.perf_counter() - t0
    table = sweep("stwsmc", scenarios.step(duration=2.0), {"k1": [50.0, 100.0],
                                                          "ki1": [500.0, 1000.0]},
                  progress=False)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        sweep_figures(table, tmp)
        res["figures_s"] = time.perf_counter() - t0
    print(f"overhead: import {res['import_s']:.2f} s, compile {res['compile_s']:.2f} s "
          f"(to C {res['compile_jit_s']:.1f} s, from the disk cache {res['load_jit_s']:.2f} s), "
          f"heat maps {res['figures_s']:.2f} s", flush=True)
    return res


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
    """Each sweep compiles its own simulator -- the in-memory cache of compiled simulators is
    emptied before each one and a loop compiled to C goes to a new, empty disk cache -- so
    "compilation included" holds; for ``jit_sizes`` the threads and processes sweeps are then
    run again on the disk cache the first one filled ("cached": what every later sweep of
    the same structure and grid costs)."""
    from supercav_ctrl import scenarios
    from supercav_ctrl.engine import simulator
    from supercav_ctrl.studies.sweep import sweep

    scen = scenarios.step()
    rows = []
    configs = [("threads", 1, "local"), ("threads", 2, "local"), ("processes", 2, "local"),
               ("threads", 2, "dask")]
    saved = os.environ.get("SUPERCAV_CTRL_CACHE")
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            for k, (parallel, jobs, executor) in enumerate(configs):
                if executor == "dask" and n < 100:
                    continue
                if parallel == "processes" and n < 10:
                    continue
                modes = ["default"]
                if n in jit_sizes:
                    if jobs == 2 and executor == "local":
                        modes.append("default cached")
                    modes += ["cvodes", "cvodes jit"]
                    if jobs == 2 and executor == "local":
                        modes.append("cvodes jit cached")
                for jit in modes:
                    if "cached" not in jit:  # cold: a cache nobody has filled
                        os.environ["SUPERCAV_CTRL_CACHE"] = str(Path(tmp) / f"{n}-{k}-{jit}")
                    load0 = _load()
                    simulator._SIMULATORS.clear()
                    opts = {} if jit.startswith("default") else \
                        {"integrator": "cvodes", "atol": 1e-6, "jit": "jit" in jit}
                    t0 = time.perf_counter()
                    table = sweep("afosmc", scen, _grid(n), jobs=jobs, parallel=parallel,
                                  executor=executor, progress=False, **opts)
                    wall = time.perf_counter() - t0
                    compile_s = sum(sim.compile_time for sim in simulator._SIMULATORS.values())
                    ok = sum(r["status"] == "ok" for r in table.rows)
                    label = "dask workers" if executor == "dask" else parallel
                    rows.append({"points": n, "parallel": label, "workers": jobs, "jit": jit,
                                 "wall_s": wall, "compile_s": compile_s,
                                 "sims_per_s": n / wall, "ok": ok,
                                 "load": [load0, _load()]})
                    print(f"{n:5d} points, {jobs} {label}, jit={jit}: {wall:.2f} s "
                          f"(compiling {compile_s:.2f} s) "
                          f"({n / wall:.1f}/s, {ok} ok)", flush=True)
    if saved is None:
        os.environ.pop("SUPERCAV_CTRL_CACHE", None)
    else:
        os.environ["SUPERCAV_CTRL_CACHE"] = saved
    return rows


def grid_points(n: int, repeat: int) -> list[dict]:
    """Both paths on ``n`` seeded points of the 1,000-point sweep's grid: the per-point
    baseline a sweep's ratio stands for (python-control: one run each; the engine compiled
    to C: median of ``repeat``)."""
    import numpy as np
    from fixed_step import _ALLOWED, _errors

    from supercav_ctrl import scenarios, simulate
    from supercav_ctrl.runs.metrics import compute_metrics
    from supercav_ctrl.studies.design import DesignSpace
    from supercav_ctrl.studies.sweep import grid_points as sweep_points

    scen = scenarios.step()
    space = DesignSpace("afosmc")
    grid = _grid(1000)
    values = sweep_points(grid)  # the points sweep() runs, in its order
    rows = []
    for k in np.random.default_rng(0).choice(len(values), n, replace=False):
        point = dict(zip(grid, values[int(k)], strict=True))
        pt = space.point(point)
        t0 = time.perf_counter()
        ref = simulate(pt.loop, scen, params=pt.params)
        t_pc = time.perf_counter() - t0
        t_eng, _ = _median_time(lambda pt=pt: simulate(pt.loop, scen, params=pt.params,
                                                       engine="casadi", integrator="cvodes",
                                                       atol=1e-6, jit=True), repeat)
        t_ndf, _ = _median_time(lambda pt=pt: simulate(pt.loop, scen, params=pt.params,
                                                       engine="casadi"), repeat)
        # accuracy at the point: every metric against cvodes at rtol 1e-10 / atol 1e-12
        tight = compute_metrics(simulate(pt.loop, scen, params=pt.params, engine="casadi",
                                         rtol=1e-10, atol=1e-12))
        off = {}
        for label, opts in (("defaults", {}),
                            ("cvodes at atol 1e-6", {"integrator": "cvodes", "atol": 1e-6}),
                            ("ndf at atol 1e-6", {"integrator": "ndf", "atol": 1e-6})):
            err = _errors(compute_metrics(simulate(pt.loop, scen, params=pt.params,
                                                   engine="casadi", **opts)), tight)
            off[label] = sorted(k for k, v in err.items() if v > _ALLOWED.get(k, 1e-4))
        rows.append({**point, "python_control_s": t_pc, "casadi_jit_s": t_eng,
                     "ndf_s": t_ndf, "python_control_rhs_calls": ref.numerics.get("rhs_calls"),
                     "metrics_off": off, "ratio": t_pc / t_eng, "load": _load()})
        print(f"grid point {point}: python-control {t_pc:.2f} s, cvodes compiled to C "
              f"{t_eng * 1e3:.1f} ms ({t_pc / t_eng:.0f}x), defaults {t_ndf * 1e3:.1f} ms "
              f"({t_pc / t_ndf:.0f}x); off by > 1e-4: {off}", flush=True)
    return rows


def oustaloup_orders(orders) -> list[dict]:
    import supercav_ctrl as sc
    from supercav_ctrl import closed_loop, scenarios, simulate
    from supercav_ctrl.runs.metrics import compute_metrics

    scen = scenarios.step()
    rows = []
    for N in orders:
        loop = closed_loop(sc.afosmc(oustaloup=sc.CONTROLLER_OUSTALOUP.replace(N=N)))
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
    sweep("afosmc", scenarios.step(), _grid(n), jobs=2, parallel="threads", progress=False,
          out={out!r})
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


BEGIN = "<!-- BEGIN GENERATED: python benchmarks/run.py -->"
END = "<!-- END GENERATED -->"


def markdown(data: dict) -> str:
    """The tables of the speed section (also written into docs/engine.md)."""
    m = data["machine"]
    single = {r["controller"]: r for r in data["single"]}
    pc = single["afosmc"]["python_control_s"]
    lines = [f"Measured by `python benchmarks/run.py` on {data['date']}: {m['cpu']}, "
             f"{m['cores']} cores, Python {m['python']}, casadi {m['casadi']}, "
             f"python-control {m['control']}; load average {data['load_start']} at the start "
             f"(the machine is shared; each row of `benchmarks/results/engine.json` records "
             f"its own).  Ratios are measured side by side in this run.", "",
             "**One 10-s scenario** (raw 3 m step; python-control: median of "
             f"{PC_REPEAT} runs; engines: median of repeated runs after the "
             "first, which compiles; *defaults*: `simulate(loop, scenario, engine=\"casadi\")`"
             ", the engine's own BDF in C at atol 1e-8; beside it 0.2's choices at its "
             "atol 1e-6):", "",
             "| controller | python-control interconnection (median; range) "
             "| python-control, compiled system | casadi engine, defaults "
             "| cvodes (atol 1e-6) | cvodes compiled to C | own BDF at atol 1e-6 "
             "| first call (compiles): defaults / cvodes / C "
             "| IAE: interconnection / compiled system / defaults / cvodes |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in data["single"]:
        lines.append(
            f"| {r['controller']} | {r['python_control_s']:.2f} s "
            f"({min(r['python_control_runs_s']):.2f}-{max(r['python_control_runs_s']):.2f}) "
            f"| {r['python_control_compiled_s']:.2f} s ({r['compiled_ratio']:.1f}x) | "
            + " | ".join(f"{r[f'{key}_s'] * 1e3:.1f} ms ({r[f'{key}_ratio']:.0f}x)"
                         for key, _ in VARIANTS)
            + f" | {r['default_first_call_s']:.2f} s / {r['cvodes_first_call_s']:.2f} s / "
            f"{r['cvodes_jit_first_call_s']:.1f} s "
            f"| {r['iae_python_control']:.6f} / {r['iae_python_control_compiled']:.6f} / "
            f"{r['iae_default']:.6f} / {r['iae_cvodes']:.6f} |")
    lines += ["", f"**Sweep throughput** (AFOSMC on the 10-s step, beta x lambda1 grids; wall "
              f"time of `sweep()` including compilation -- each sweep compiles its own "
              f"simulator; ratio: one python-control run ({pc:.2f} s, above) per point over "
              f"the sweep's time per point):", "",
              "| points | workers | how | integration | wall [s] "
              "| of which compiling (or loading) the simulator [s] | per point [ms] | ratio |",
              "|---|---|---|---|---|---|---|---|"]
    how = {"default": "defaults (own BDF in C, atol 1e-8)",
           "default cached": "defaults, loaded from the disk cache",
           "cvodes": "cvodes, atol 1e-6", "cvodes jit": "cvodes compiled to C, atol 1e-6",
           "cvodes jit cached": "cvodes compiled to C, from the disk cache"}
    for r in data["sweeps"]:
        per = r["wall_s"] / r["points"]
        lines.append(f"| {r['points']} | {r['workers']} | {r['parallel']} | "
                     f"{how[r['jit']]} | {r['wall_s']:.2f} | "
                     f"{r['compile_s']:.2f} | {per * 1e3:.1f} | {pc / per:.0f}x |")
    g = data.get("grid_points") or []
    if g:
        mean_pc = statistics.mean(r["python_control_s"] for r in g)
        mean_eng = statistics.mean(r["casadi_jit_s"] for r in g)
        mean_ndf = statistics.mean(r["ndf_s"] for r in g)
        rhs = statistics.mean(r["python_control_rhs_calls"] for r in g)
        rhs0 = single["afosmc"]["python_control_rhs_calls"]
        big = [r for r in data["sweeps"] if r["points"] == 1000 and r["workers"] == 2
               and r["parallel"] == "processes"]
        lines += ["", f"**At the sweep's own points** ({len(g)} seeded points of the "
                  f"1,000-point grid, one run each side by side): python-control "
                  f"{min(r['python_control_s'] for r in g):.2f}-"
                  f"{max(r['python_control_s'] for r in g):.2f} s (mean {mean_pc:.2f} s; "
                  f"{rhs:.0f} right-hand-side calls on average against {rhs0} at the "
                  f"default point); the engine on its defaults "
                  f"{min(r['ndf_s'] for r in g) * 1e3:.1f}-"
                  f"{max(r['ndf_s'] for r in g) * 1e3:.1f} ms (mean {mean_ndf * 1e3:.1f} ms): "
                  f"{mean_pc / mean_ndf:.0f}x a point, against "
                  f"{single['afosmc']['default_ratio']:.0f}x at the default point; cvodes "
                  f"compiled to C at atol 1e-6 {mean_eng * 1e3:.1f} ms "
                  f"({mean_pc / mean_eng:.0f}x).  Against that mean the 1,000-point sweep on "
                  "2 processes is "
                  + ", ".join(f"{mean_pc / (r['wall_s'] / r['points']):.0f}x ({how[r['jit']]})"
                              for r in big) + ".  Every metric against cvodes at rtol 1e-10 "
                  "/ atol 1e-12 at these points (1e-4 relative, chattering 5 %; floors as "
                  "`benchmarks/fixed_step.py`): "
                  + "; ".join(f"{label} {sum(bool(r['metrics_off'][label]) for r in g)} of "
                              f"{len(g)} points with a metric off ("
                              + (", ".join(sorted({k for r in g for k in r['metrics_off'][label]}))
                                 or "none") + ")"
                              for label in g[0]["metrics_off"]) + "."]
    o = data["overhead"]
    lines += ["", f"**Fixed overhead**: importing the toolbox {o['import_s']:.2f} s; compiling "
              f"the AFOSMC loop for cvodes {o['compile_s']:.2f} s interpreted, "
              f"{o['compile_jit_s']:.1f} s to C, {o['load_jit_s']:.2f} s to load it "
              f"compiled from the disk cache; the heat maps of a two-axis sweep "
              f"{o['figures_s']:.2f} s.", "",
              "**Cost against the Oustaloup order N** (AFOSMC, 10-s step, the engine on its "
              "defaults):", "",
              "| N | loop states | python-control [s] | casadi [ms] | ratio | IAE python-control "
              "| IAE casadi | overshoot [%] |", "|---|---|---|---|---|---|---|---|"]
    for r in data["orders"]:
        lines.append(f"| {r['N']} | {r['states']} | {r['python_control_s']:.2f} | "
                     f"{r['casadi_s'] * 1e3:.1f} | {r['ratio']:.0f}x | "
                     f"{r['iae_python_control']:.4f} | {r['iae_casadi']:.4f} | "
                     f"{r['overshoot']:.2f} |")
    mem = data["memory"]
    lines += ["", f"**Peak memory**: a {mem['points']}-point sweep (2 threads, writing "
              f"`sweep.csv` and figures) peaked at {mem['sweep_peak_rss_mib']:.0f} MiB "
              f"resident, against {mem['idle_peak_rss_mib']:.0f} MiB for a process that only "
              f"imports the engine (+{mem['extra_mib']:.0f} MiB); it took "
              f"{mem['sweep_wall_s']:.1f} s."]
    return "\n".join(lines)


def update_doc(path: Path, text: str) -> None:
    doc = path.read_text()
    if BEGIN not in doc:
        raise SystemExit(f"{path} has no {BEGIN} marker")
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    path.write_text(head + BEGIN + "\n" + text + "\n" + END + tail)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a smoke run)")
    args = ap.parse_args(argv)
    data = {"date": time.strftime("%Y-%m-%d %H:%M"), "machine": _machine(),
            "load_start": _load()}
    # A disk cache of this run's own: what is compiled is compiled here, not found from
    # an earlier run (the sweeps use one cache per measurement, see sweeps()).
    cache = tempfile.TemporaryDirectory()
    os.environ["SUPERCAV_CTRL_CACHE"] = cache.name
    t0 = time.perf_counter()
    data["single"] = single_runs(repeat=2 if args.quick else 15)
    data["overhead"] = overhead()
    data["grid_points"] = grid_points(2 if args.quick else 12, repeat=2 if args.quick else 5)
    sizes = (1, 10) if args.quick else (1, 10, 100, 1000)
    data["sweeps"] = sweeps(sizes, jit_sizes=() if args.quick else (1000,))
    data["orders"] = oustaloup_orders((3, 5) if args.quick else (3, 5, 7, 10))
    data["memory"] = memory(10 if args.quick else 1000)
    data["total_s"] = time.perf_counter() - t0
    OUT.mkdir(parents=True, exist_ok=True)
    suffix = "_quick" if args.quick else ""
    (OUT / f"engine{suffix}.json").write_text(json.dumps(data, indent=2) + "\n")
    (OUT / f"engine{suffix}.md").write_text(f"# Engine benchmarks\n\n{markdown(data)}\n")
    if not args.quick:
        update_doc(Path(__file__).resolve().parents[1] / "docs" / "engine.md", markdown(data))
    print(f"wrote {OUT / f'engine{suffix}.json'} and .md ({data['total_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
