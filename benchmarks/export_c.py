"""The exported C controller: agreement, cost per step, size, memory, and what sampling costs.

For the AFOSMC, the STWSMC, the state feedback and a user's controller
(``tests/test_user_controller.py:lqr_controller``, loaded as FILE.py:FACTORY):

1. **agreement** on every scenario at TS = 1 ms: the C controller against the
   Python digital controller (``closed_loop(discretize(ctrl, Ts))`` through
   python-control): outputs on the Python loop's recorded inputs, metrics of
   the C loop (``closed_loop(c_system(ctrl))``, the same sampled-data loop through
   the same ``run``) against the Python loop's;
2. **cost**: a C ``main`` (:func:`timing_program`) times each ``NAME_step``
   (``clock_gettime``) over the inputs of a 10-s mass-change run; median, 99th
   percentile and maximum, the mean of an untimed pass; bytes of the source, of
   the object (``size``), ``sizeof`` the state struct (parameters included),
   stack of ``step`` (``-fstack-usage``);
3. **discretization**: the continuous loop (python-control, BDF) against the
   digital loop at 1 ms and 5 ms on every scenario; the default step at 1-10 ms
   (the bound on TS);
4. **filters**: the zero-order-hold Oustaloup filters (what ``discretize``
   does) against the continuous ones, in band [0.1, 10] rad/s and over
   [1e-3, min(1e3, pi/TS)], beside Tustin's; and the AFOSMC with a Tustin bank
   (its direct terms Tustin's too) in closed loop, for comparison;
5. **boundary layer**: the AFOSMC with wider boundary layers at 2-5 ms.

Run: ``python benchmarks/export_c.py`` (about 10 minutes on 2 cores; writes
``benchmarks/results/export_c.{json,md}``).  Timings on a shared machine are
noisy: the maximum of a step is the operating system's as much as the code's.
"""

from __future__ import annotations

import json
import math
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from unittest import mock

import casadi
import control as ct
import numpy as np

import supercav_ctrl as sc
import supercav_ctrl.fractional as fr
from supercav_ctrl.controllers.registry import resolve_controller
from supercav_ctrl.engine import c_compiler
from supercav_ctrl.export import (
    STRICT_FLAGS,
    CController,
    ExportedController,
    c_system,
    compile_library,
    export_c,
    verify,
)
from supercav_ctrl.export.harness import controller_inputs

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results"
USER = f"{ROOT / 'tests' / 'test_user_controller.py'}:lqr_controller"
CONTROLLERS = {"afosmc": "afosmc", "stwsmc": "stwsmc", "state-feedback": "state-feedback",
               "lqr (user)": USER}
SHAPED = {"shape": "septic", "time": 1.0, "pitch": "flight-path"}
KEYS = ("iae", "overshoot", "settling_time", "steady_state_error", "chattering",
        "time_saturated", "disturbance_attenuation")


def scenario(name: str, label: str):
    """The scenario a controller flies: the user's LQR is designed for a shaped reference."""
    return sc.scenarios.make_scenario(name, **(SHAPED if label.startswith("lqr") else {}))


def exported(label: str, Ts: float, work: Path):
    e = export_c(CONTROLLERS[label], Ts, work / f"{label.split()[0]}_{Ts:g}")
    return e, CController(e, compile_library(e))


def fly_c(ctrl: CController, scen):
    """The C controller flying the plant: ``run`` of ``closed_loop(c_system(ctrl))``."""
    return sc.run(sc.closed_loop(c_system(ctrl)), scen)


def fmt(v, digits=4):
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    if v == 0:
        return "0"
    return f"{v:.{digits}g}" if abs(v) >= 1e-3 else f"{v:.1e}"


# ----------------------------------------------------------------------------- 1. agreement
def agreement(work: Path) -> list[dict]:
    rows = []
    for label in CONTROLLERS:
        e, ctrl = exported(label, 1e-3, work)
        for name in sc.scenarios.SCENARIOS:
            t0 = time.perf_counter()
            a = verify(ctrl, scenario(name, label))
            floored = a.metric_errors(1e-9, 1e-12)
            worst = max(floored, key=floored.get)
            rows.append({"controller": label, "scenario": name, "samples": a.samples,
                         "output_error": a.max_output_error,
                         "metric_error": a.max_metric_error,
                         "metric_error_floored": floored[worst],
                         "worst_metric": worst if floored[worst] > 0 else "none",
                         "metrics_agree_1e-9": a.metrics_agree(1e-9, 1e-12),
                         "iae_python": a.python.metrics["iae"], "iae_c": a.c.metrics["iae"],
                         "wall_python_and_c": time.perf_counter() - t0})
            print("agreement", rows[-1], flush=True)
    return rows


# ----------------------------------------------------------------------------- 2. cost
def timing_program(e: ExportedController, path) -> Path:
    """Write a C ``main`` that runs ``NAME_step`` on recorded inputs and times every step.

    Usage: ``prog INPUTS OUTPUTS TIMES`` -- ``INPUTS`` raw doubles (samples x
    ``NAME_N_IN``), ``OUTPUTS`` receives the outputs, ``TIMES`` the wall time of
    each step [ns] as doubles; it prints the struct sizes and the mean step over
    an untimed second pass.
    """
    n, up = e.name, e.name.upper()
    text = f"""/* Timing of {n}_step on recorded inputs (benchmark; not part of the export). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{n}.h"

static {n}_state state;

static double now_ns(void) {{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}}

int main(int argc, char **argv) {{
    FILE *f;
    long n, i;
    double *in, *out, *dt, t0, t1;
    if (argc != 4) {{ fprintf(stderr, "usage: %s INPUTS OUTPUTS TIMES\\n", argv[0]); return 2; }}
    f = fopen(argv[1], "rb");
    if (!f) return 2;
    fseek(f, 0, SEEK_END);
    n = ftell(f) / (long)(sizeof(double) * {up}_N_IN);
    fseek(f, 0, SEEK_SET);
    in = malloc(sizeof(double) * (size_t)(n * {up}_N_IN + 1));
    out = malloc(sizeof(double) * (size_t)(n * {up}_N_OUT + 1));
    dt = malloc(sizeof(double) * (size_t)(n + 1));
    if (!in || !out || !dt) return 2;
    if (fread(in, sizeof(double), (size_t)(n * {up}_N_IN), f) != (size_t)(n * {up}_N_IN))
        return 2;
    fclose(f);
    {n}_init(&state);
    for (i = 0; i < n; ++i) {{
        t0 = now_ns();
        if ({n}_step(&state, in + i * {up}_N_IN, out + i * {up}_N_OUT)) return 1;
        t1 = now_ns();
        dt[i] = t1 - t0;
    }}
    f = fopen(argv[2], "wb");
    if (!f) return 2;
    fwrite(out, sizeof(double), (size_t)(n * {up}_N_OUT), f);
    fclose(f);
    f = fopen(argv[3], "wb");
    if (!f) return 2;
    fwrite(dt, sizeof(double), (size_t)n, f);
    fclose(f);
    {n}_init(&state);
    t0 = now_ns();
    for (i = 0; i < n; ++i) {n}_step(&state, in + i * {up}_N_IN, out + i * {up}_N_OUT);
    t1 = now_ns();
    t0 = (t1 - t0) / (double)n;
    t1 = now_ns() - now_ns();
    printf("samples %ld\\nsizeof_state %lu\\nsizeof_params %lu\\nmean_untimed_ns %.1f\\n"
           "clock_overhead_ns %.1f\\n", n, (unsigned long)sizeof({n}_state),
           (unsigned long)sizeof({n}_params), t0, -t1);
    free(in); free(out); free(dt);
    return 0;
}}
"""
    path = Path(path)
    path.write_text(text)
    return path


def _stack(su_file: Path, name: str) -> dict:
    usage = {}
    for line in su_file.read_text().splitlines():
        where, nbytes, _kind = line.split("\t")
        usage[where.rsplit(":", 1)[-1]] = int(nbytes)
    chain = [f for f in usage if f == f"{name}_step" or f.startswith(f"{name}_casadi_f")
             or f in (f"{name}_casadi_output", f"{name}_casadi_update")]
    step = usage.get(f"{name}_step", 0)
    deepest = max((usage[f] for f in chain if f != f"{name}_step"), default=0)
    return {"step": step, "deepest_callee": deepest, "chain_bound": step + 2 * deepest}


def cost(work: Path, cc: str) -> list[dict]:
    rows = []
    for label in CONTROLLERS:
        e, ctrl = exported(label, 1e-3, work)
        res = fly_c(ctrl, scenario("mass_change", label))
        U = controller_inputs(e, res.signals)
        build = work / f"timing_{e.name}"
        build.mkdir(exist_ok=True)
        U.tofile(build / "in.bin")
        obj = build / f"{e.name}.o"
        subprocess.run([cc, *STRICT_FLAGS, "-O2", "-fstack-usage", "-c", str(e.source), "-o",
                        str(obj)], check=True, cwd=build)
        su = build / f"{e.name}.su"
        size = subprocess.run(["size", "-A", str(obj)], capture_output=True, text=True,
                              check=True).stdout
        sections = {m.group(1): int(m.group(2))
                    for m in re.finditer(r"^(\.\S+)\s+(\d+)", size, re.M)}
        prog = timing_program(e, build / "timing.c")
        exe = build / "timing"
        subprocess.run([cc, *STRICT_FLAGS, "-O2", "-I", str(e.directory), "-o", str(exe),
                        str(prog), str(e.source), "-lm"], check=True)
        run = subprocess.run([str(exe), str(build / "in.bin"), str(build / "out.bin"),
                              str(build / "dt.bin")], capture_output=True, text=True,
                             check=True)
        stats = dict(line.split() for line in run.stdout.splitlines())
        dt = np.fromfile(build / "dt.bin")
        rows.append({
            "controller": label, "states": e.nx, "inputs": e.nin, "outputs": e.nout,
            "parameters": e.nparams, "samples": int(stats["samples"]),
            "median_ns": float(np.median(dt)), "p99_ns": float(np.percentile(dt, 99)),
            "max_ns": float(dt.max()), "mean_untimed_ns": float(stats["mean_untimed_ns"]),
            "clock_overhead_ns": float(stats["clock_overhead_ns"]),
            "source_bytes": e.source.stat().st_size, "header_bytes": e.header.stat().st_size,
            "text_bytes": sections.get(".text", 0), "rodata_bytes": sections.get(".rodata", 0),
            "data_bytes": sections.get(".data", 0), "bss_bytes": sections.get(".bss", 0),
            "sizeof_state": int(stats["sizeof_state"]),
            "sizeof_params": int(stats["sizeof_params"]),
            "stack": _stack(su, e.name) if su.exists() else {},
        })
        print("cost", rows[-1], flush=True)
    return rows


# ----------------------------------------------------------------------------- 3. sampling
def discretization(work: Path) -> list[dict]:
    rows = []
    for label, controller in CONTROLLERS.items():
        ctrl, _, _ = resolve_controller(controller)
        libs = {Ts: exported(label, Ts, work)[1] for Ts in (1e-3, 5e-3)}
        for name in sc.scenarios.SCENARIOS:
            scen = scenario(name, label)
            t0 = time.perf_counter()
            cont = sc.run(sc.closed_loop(ctrl), scen)
            row = {"controller": label, "scenario": name, "continuous_status": cont.status,
                   "continuous_wall": time.perf_counter() - t0,
                   "continuous": {k: cont.metrics[k] for k in KEYS}}
            for Ts, lib in libs.items():
                dig = fly_c(lib, scen)
                row[f"{Ts:g}"] = {"status": dig.status, "message": dig.message,
                                  **{k: dig.metrics[k] for k in KEYS}}
            rows.append(row)
            print("discretization", row, flush=True)
    return rows


def sample_time_bound(work: Path) -> list[dict]:
    rows = []
    for label in CONTROLLERS:
        for Ts in (1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 7e-3, 1e-2):
            _, lib = exported(label, Ts, work)
            res = fly_c(lib, scenario("step", label))
            rows.append({"controller": label, "sample_time": Ts, "status": res.status,
                         "message": res.message, "iae": res.metrics["iae"],
                         "chattering": res.metrics["chattering"],
                         "overshoot": res.metrics["overshoot"]})
            print("bound", rows[-1], flush=True)
    return rows


# ----------------------------------------------------------------------------- 4. filters
def filter_errors() -> list[dict]:
    o = sc.CONTROLLER_OUSTALOUP
    rows = []
    for alpha in (0.95, -0.05):
        for Ts in (1e-3, 5e-3):
            for method, form in (("zoh", "cascade"), ("zoh", "modal"), ("bilinear", "cascade")):
                settings = o.replace(form=form)
                d = ct.sample_system(settings.filter(alpha), Ts, method=method)
                for band in ((0.1, 10.0), (o.wb, o.wh)):
                    r = fr.sampled_filter_error(alpha, Ts, settings, band=band, method=method)
                    rows.append({**r, "form": form, "band": list(r["band"]),
                                 "D_discrete": float(np.asarray(d.D)[0, 0])})
    return rows


def tustin_afosmc(Ts: float):
    """The digital AFOSMC with its Oustaloup bank discretized by Tustin -- the direct terms
    the core adds are Tustin's too, so each filter is Tustin's of the whole filter -- built
    from the package's own blocks (a comparison, not a toolbox option)."""
    import importlib

    afm = importlib.import_module("supercav_ctrl.controllers.afosmc")
    original = afm.fractional_bank
    holder = {}

    def bank(settings, name):
        cont, direct = original(settings, name)
        A, B, C = (np.asarray(M) for M in (cont.A, cont.B, cont.C))

        def full_direct(row, col, d):
            full = ct.ss(A, B[:, [col]], C[[row]], [[d]])
            return float(np.asarray(ct.sample_system(full, Ts, method="bilinear").D)[0, 0])

        holder["bank"] = cont
        return cont, (full_direct(0, 0, direct[0]), direct[1], full_direct(2, 0, direct[2]))

    with mock.patch.object(afm, "fractional_bank", bank):
        ctrl = sc.discretize(afm.afosmc(), Ts)
    cont = holder["bank"]
    d = ct.sample_system(cont, Ts, method="bilinear")
    i = [s.name for s in ctrl.syslist].index(cont.name)
    ctrl.syslist[i] = ct.ss(d.A, d.B, d.C, np.zeros_like(np.asarray(d.D)), Ts,
                            inputs=cont.input_labels, outputs=cont.output_labels,
                            states=cont.state_labels, name=cont.name)
    return ctrl


def tustin_closed_loop(work: Path) -> list[dict]:
    rows = []
    for Ts in (1e-3, 2e-3, 5e-3):
        for variant in ("zoh", "tustin"):
            ctrl = tustin_afosmc(Ts) if variant == "tustin" else "afosmc"
            e = export_c(ctrl, Ts, work / f"afosmc_{variant}_{Ts:g}", name=f"afosmc_{variant}")
            lib = CController(e, compile_library(e))
            for name in ("step", "mass_change"):
                res = fly_c(lib, sc.scenarios.make_scenario(name))
                rows.append({"bank": variant, "sample_time": Ts, "scenario": name,
                             "status": res.status, "iae": res.metrics["iae"],
                             "chattering": res.metrics["chattering"]})
                print("tustin", rows[-1], flush=True)
    return rows


def boundary_layer(work: Path) -> list[dict]:
    """The AFOSMC with its boundary layers widened: TS k/phi against the chattering."""
    rows = []
    for Ts, factor in ((2e-3, 1), (2e-3, 2), (3e-3, 2), (4e-3, 2), (4e-3, 4), (5e-3, 4)):
        e = export_c("afosmc", Ts, work / f"phi_{Ts:g}_{factor}", name="afosmc_phi",
                     settings={"phi1": 0.2 * factor, "phi2": 0.8 * factor})
        res = fly_c(CController(e, compile_library(e)), sc.scenarios.step())
        rows.append({"sample_time": Ts, "phi_factor": factor,
                     "ts_k_over_phi": Ts * 100.0 / (0.2 * factor), "status": res.status,
                     "iae": res.metrics["iae"], "chattering": res.metrics["chattering"]})
        print("boundary layer", rows[-1], flush=True)
    return rows


# ----------------------------------------------------------------------------- report
def markdown(data: dict) -> str:
    m = data["machine"]
    lines = [f"Machine: {m['platform']}, {m['cpu']}, Python {m['python']}, casadi {m['casadi']}, "
             f"{m['cc']}, {m['date']}", "",
             "## Agreement with the Python digital controller (TS = 1 ms)", "",
             "| controller | scenario | samples | outputs (max, rel. to max(1, \\|y\\|)) | "
             "metrics (max rel.) | with a floor of 1e-12 (largest) | within 1e-9 | IAE Python | "
             "IAE C |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in data["agreement"]:
        lines.append(f"| {r['controller']} | {r['scenario']} | {r['samples']} | "
                     f"{r['output_error']:.1e} | {r['metric_error']:.1e} | "
                     f"{r['metric_error_floored']:.1e} ({r['worst_metric']}) | "
                     f"{'yes' if r['metrics_agree_1e-9'] else 'NO'} | {r['iae_python']:.10g} | "
                     f"{r['iae_c']:.10g} |")
    lines += ["", "## Cost per step, size, memory (TS = 1 ms, inputs of a 10-s mass-change run, "
              "gcc -O2)", "",
              "| controller | states | params | median [µs] | p99 [µs] | max [µs] | mean untimed "
              "[µs] | .c [bytes] | .text [bytes] | .rodata [bytes] | sizeof state [bytes] "
              "(params) | stack of step [bytes] |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["cost"]:
        st = r["stack"]
        lines.append(f"| {r['controller']} | {r['states']} | {r['parameters']} | "
                     f"{r['median_ns'] / 1e3:.3g} | {r['p99_ns'] / 1e3:.3g} | "
                     f"{r['max_ns'] / 1e3:.3g} | {r['mean_untimed_ns'] / 1e3:.3g} | "
                     f"{r['source_bytes']} | {r['text_bytes']} | {r['rodata_bytes']} | "
                     f"{r['sizeof_state']} ({r['sizeof_params']}) | "
                     f"{st.get('step', '?')} + {st.get('deepest_callee', '?')} |")
    lines += ["", f"clock_gettime overhead per timed step: "
              f"{max(r['clock_overhead_ns'] for r in data['cost']):.0f} ns (included above).",
              "", "## Discretization: the digital loop against the continuous one", "",
              "| controller | scenario | IAE continuous | IAE 1 ms (Δ %) | IAE 5 ms (Δ %) | "
              "overshoot cont. / 1 ms / 5 ms [%] | chattering cont. / 1 ms / 5 ms [rad/s] |",
              "|---|---|---|---|---|---|---|"]

    def delta(d, c):
        if d["status"] != "ok":
            return f"{d['status']}"
        return f"{d['iae']:.5g} ({100 * (d['iae'] - c) / c:+.3f})"

    for r in data["discretization"]:
        c, a, b = r["continuous"], r["0.001"], r["0.005"]
        lines.append(f"| {r['controller']} | {r['scenario']} | {c['iae']:.5g} | "
                     f"{delta(a, c['iae'])} | {delta(b, c['iae'])} | "
                     f"{fmt(c['overshoot'], 3)} / {fmt(a['overshoot'], 3)} / "
                     f"{fmt(b['overshoot'], 3)} | {fmt(c['chattering'], 3)} / "
                     f"{fmt(a['chattering'], 3)} / {fmt(b['chattering'], 3)} |")
    lines += ["", "Default step, sample time against the loop (C controller):", "",
              "| controller | " + " | ".join(f"{r['sample_time'] * 1e3:g} ms" for r in
                                              data["bound"] if r["controller"] == "afosmc")
              + " |", "|---|" + "---|" * sum(r["controller"] == "afosmc" for r in data["bound"])]
    for label in CONTROLLERS:
        cells = []
        for r in data["bound"]:
            if r["controller"] != label:
                continue
            cells.append("diverges" if r["status"] != "ok" else
                         f"{r['iae']:.4g} ({fmt(r['chattering'], 2)})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "(IAE [m s], in brackets the chattering [rad/s].)", "",
              "## Oustaloup filters: discrete against continuous (N = 5, [1e-3, 1e3] rad/s)", "",
              "| alpha | TS | method (form) | band [rad/s] | max rel. error | max dB | max deg | "
              "D of the discrete filter |", "|---|---|---|---|---|---|---|---|"]
    for r in data["filters"]:
        lines.append(f"| {r['alpha']} | {r['sample_time'] * 1e3:g} ms | {r['method']} "
                     f"({r['form']}) | [{r['band'][0]:g}, {r['band'][1]:.4g}] | "
                     f"{r['relative']:.2e} | {r['dB']:.3g} | {r['deg']:.3g} | "
                     f"{r['D_discrete']:.4g} |")
    lines += ["", "## AFOSMC with a Tustin bank, in closed loop (comparison)", "",
              "| TS | scenario | ZOH bank (toolbox): IAE (chattering) | Tustin bank: IAE "
              "(chattering) |", "|---|---|---|---|"]
    tl = data["tustin"]
    for Ts in sorted({r["sample_time"] for r in tl}):
        for name in ("step", "mass_change"):
            cell = {}
            for r in tl:
                if r["sample_time"] == Ts and r["scenario"] == name:
                    cell[r["bank"]] = ("diverges" if r["status"] != "ok" else
                                       f"{r['iae']:.5g} ({fmt(r['chattering'], 2)})")
            lines.append(f"| {Ts * 1e3:g} ms | {name} | {cell['zoh']} | {cell['tustin']} |")
    lines += ["", "## AFOSMC with wider boundary layers (default step, C loop)", "",
              "| TS | phi / default | TS k/phi | IAE [m s] | chattering [rad/s] |",
              "|---|---|---|---|---|"]
    for r in data["boundary_layer"]:
        lines.append(f"| {r['sample_time'] * 1e3:g} ms | × {r['phi_factor']} | "
                     f"{r['ts_k_over_phi']:.3g} | "
                     + (f"{r['iae']:.4g} | {fmt(r['chattering'], 2)} |" if r["status"] == "ok"
                        else "diverges | — |"))
    return "\n".join(lines) + "\n"


def main() -> int:
    cc = c_compiler()
    if cc is None:
        print("no C compiler: install gcc or clang, or set CC", file=sys.stderr)
        return 2
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    cpu = next((line.split(":", 1)[1].strip() for line in
                Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name")),
               platform.processor()) if Path("/proc/cpuinfo").exists() else platform.processor()
    data = {"machine": {"platform": platform.platform(), "cpu": cpu,
                        "python": platform.python_version(), "casadi": casadi.__version__,
                        "cc": version.splitlines()[0] if version else cc,
                        "date": time.strftime("%Y-%m-%d")}}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        data["filters"] = filter_errors()
        data["cost"] = cost(work, cc)
        data["bound"] = sample_time_bound(work)
        data["tustin"] = tustin_closed_loop(work)
        data["boundary_layer"] = boundary_layer(work)
        data["discretization"] = discretization(work)
        data["agreement"] = agreement(work)
    data["wall_time"] = time.perf_counter() - t0
    OUT.mkdir(exist_ok=True)
    (OUT / "export_c.json").write_text(json.dumps(data, indent=2, default=str) + "\n")
    (OUT / "export_c.md").write_text(markdown(data))
    print(markdown(data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
