"""The digital controller exported as C: it compiles strictly, and it is the Python one.

Each controller -- AFOSMC, STWSMC, state feedback and a user's python-control
controller (``lqr_controller`` of ``test_user_controller.py``, a plain numpy
``ct.nlsys``) -- is exported at TS = 1 ms, compiled with ``cc -std=c99 -Wall
-Wextra -Werror`` and loaded with ctypes.  Against the Python digital
controller (``closed_loop(discretize(ctrl, Ts))`` through python-control, one
10-s run per controller): the outputs of the C controller fed the Python
loop's recorded inputs agree to 1e-12 at every one of the 10,001 samples, and
the C controller flying the plant -- ``closed_loop(c_system(ctrl))``, the same
sampled-data loop, run by the same ``run`` -- gives the same metrics to 1e-9.
"""

import importlib.util
import re
import shutil
import subprocess
import time
from pathlib import Path

import control as ct
import numpy as np
import pytest
from test_user_controller import DESIGNED, lqr_controller

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.cli.export import metrics_summary
from supercav_ctrl.cli.main import main
from supercav_ctrl.controllers.registry import CONTROLLERS
from supercav_ctrl.engine.cache import c_compiler
from supercav_ctrl.export import (
    MAX_SAMPLE_TIME,
    STRICT_FLAGS,
    Agreement,
    CController,
    c_system,
    compile_library,
    export_c,
    replay,
    verify,
)
from supercav_ctrl.export.codegen import void_unused_parameters
from supercav_ctrl.export.harness import controller_inputs, controller_outputs
from supercav_ctrl.export.text import c_identifier
from supercav_ctrl.fractional import sampled_filter_error
from supercav_ctrl.loop.assembly import LOOP_SIGNALS, SIGNAL_UNITS
from supercav_ctrl.model.discretize import discretization_of
from supercav_ctrl.runs.metrics import METRIC_KEYS
from supercav_ctrl.runs.simulation import RunResult, run

TS = 1e-3
CC = c_compiler()
USER = f"{Path(__file__).with_name('test_user_controller.py')}:lqr_controller"
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler on the PATH (cc, gcc or clang; "
                              "or set CC): the exported code cannot be compiled")
#: The controllers, with the scenario each flies (the user's LQR has no integral action and
#: is designed for a shaped reference: the raw step makes it lose the vehicle).
CASES = {"afosmc": ("afosmc", scenarios.step()), "stwsmc": ("stwsmc", scenarios.step()),
         "state-feedback": ("state-feedback", scenarios.step()),
         "lqr": (lqr_controller, DESIGNED)}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """``get(case) -> (exported, CController, python RunResult)``, built once per case."""
    cache = {}

    def get(case):
        if case not in cache:
            controller, scenario = CASES[case]
            e = export_c(controller, TS, tmp_path_factory.mktemp(f"export_{case}"))
            ctrl = CController(e, compile_library(e))
            python = run(sc.closed_loop(e.system), scenario)
            assert python.status == "ok", python.message
            cache[case] = (e, ctrl, python)
        return cache[case]

    return get


# ----------------------------------------------------------------------------- agreement
@needs_cc
@pytest.mark.parametrize("case", list(CASES))
def test_c_equals_the_python_digital_controller_on_a_10s_scenario(built, case):
    e, ctrl, python = built(case)
    agreement = verify(ctrl, CASES[case][1], python=python)
    assert agreement.samples == 10_001  # 10 s at 1 ms, every sample recorded
    assert agreement.max_output_error <= 1e-12, agreement.output_error
    c = agreement.c
    assert c.status == "ok" and c.signals["time"].size == 10_001
    assert abs(c.signals["z"][-1] - 3.0) < 0.05 and c.metrics["max_deflection"] <= 0.35 + 1e-12
    assert agreement.metrics_agree(rtol=1e-9, atol=1e-12), agreement.metric_errors()
    assert c.metrics["iae"] == pytest.approx(python.metrics["iae"], rel=1e-12)
    # the two loops are one loop but for the controller: their trajectories and records agree
    assert np.max(np.abs(c.signals["z"] - python.signals["z"])) < 1e-9
    assert c.label == f"{e.name} (C)/step" and c.controller == python.controller
    assert c.numerics["exported_c"]["library"].startswith(f"lib{e.name}_")
    same = ("controller", "engine", "solver", "sample_time", "substeps", "actuator_delta_max",
            "divergence_bounds")
    assert {k: c.numerics[k] for k in same} == {k: python.numerics[k] for k in same}
    assert c.numerics["sample_time"] == TS
    # the controller moved: its outputs span a real range, so the agreement means something
    assert agreement.output_scale["delta_e"] > 0.05


@needs_cc
def test_c_system_is_the_digital_controller_as_a_function_of_t_x_u(built, rng):
    """Its outputs and next state are the Python digital controller's at any (t, x, u), in
    any order of calls (python-control asks for outputs several times per sample), and the
    loop it closes is the Python loop's but for the controller block."""
    e, ctrl, _ = built("stwsmc")
    sys = c_system(ctrl)
    assert (sys.dt, sys.name, sys.settings) == (TS, e.system.name, e.system.settings)
    assert (sys.input_labels, sys.output_labels, sys.state_labels) == (
        e.system.input_labels, e.system.output_labels, e.system.state_labels)
    points = [(k * TS, rng.normal(size=e.nx), rng.normal(size=e.nin)) for k in (7, 0, 4321)]
    for t, x, u in [*points, *points[::-1]]:
        y, x_next = sys._out(t, x, u), sys._rhs(t, x, u)
        np.testing.assert_allclose(y, e.system._out(t, x, u), rtol=0, atol=1e-12)
        np.testing.assert_allclose(x_next, e.system._rhs(t, x, u), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(sys._out(t, x, u), y)  # the same answer again
        assert ctrl.k == round(t / TS) + 1  # NAME_step ran at sample k = t / TS
    c_loop, py_loop = sc.closed_loop(sys), sc.closed_loop(e.system)
    assert c_loop.state_labels == py_loop.state_labels
    assert c_loop.output_labels == py_loop.output_labels
    assert (c_loop.sample_time, c_loop.delta_max) == (py_loop.sample_time, py_loop.delta_max)

@needs_cc
def test_replay_is_the_recorded_controller_of_the_loop(built):
    e, ctrl, python = built("stwsmc")
    U, Y = controller_inputs(e, python.signals), controller_outputs(e, python.signals)
    assert U.shape == (10_001, 10) and Y.shape == (10_001, 6)
    Yc = replay(ctrl, python.signals)
    np.testing.assert_allclose(Yc, Y, rtol=0, atol=1e-13)
    assert ctrl.k == 10_001 and np.all(ctrl.x != 0)  # the super-twisting integrators moved
    ctrl.init()
    assert ctrl.k == 0 and np.all(ctrl.x == 0)
    np.testing.assert_array_equal(ctrl.params, e.defaults)


@needs_cc
@pytest.mark.parametrize("case, key, value", [("afosmc", "lambda1", 20.0),
                                              ("lqr", "gain", 1.5)])
def test_a_parameter_changed_at_run_time_is_the_python_controller_with_it(built, case, key,
                                                                          value):
    """Change a gain in the struct after 2 s; the Python controller with that gain from the
    same state gives the same outputs (controller alone, on the loop's recorded inputs)."""
    e, ctrl, python = built(case)
    m, n = 2000, 3001
    U = controller_inputs(e, python.signals)[:n]
    T = python.signals["time"][:n]
    ctrl.init()
    first = ctrl.run(U[:m])
    ctrl.params[ctrl.index(key)] = value
    second = ctrl.run(U[m:])
    c_out = np.vstack([first, second])
    sys = e.system
    part1 = ct.input_output_response(sys, T[:m + 1], U[:m + 1].T, X0=0)
    x_m = part1.states[:, m] if sys.nstates else 0
    part2 = ct.input_output_response(sys, T[m:], U[m:].T, X0=x_m, params={key: value})
    py_out = np.hstack([part1.outputs[:, :m], part2.outputs]).T
    scale = np.maximum(1.0, np.abs(py_out).max(axis=0))
    assert np.max(np.abs(c_out - py_out) / scale) <= 1e-12
    unchanged = ct.input_output_response(sys, T[m:], U[m:].T, X0=x_m).outputs.T
    assert np.max(np.abs(second - unchanged)) > 1e-4  # the gain matters


@needs_cc
def test_the_c_loop_flies_every_scenario(built):
    """``run`` flies the C loop on the scenarios (the step: above); on the disturbance
    (shortened to the attenuation's window, 3-4 s) both loops fly it and its undisturbed
    twin, and agree."""
    e, ctrl, _ = built("afosmc")
    loop = sc.closed_loop(c_system(ctrl))
    agreement = verify(ctrl, scenarios.disturbance(duration=4.0))
    assert agreement.max_output_error <= 1e-12
    assert agreement.metrics_agree(rtol=1e-9, atol=1e-12), agreement.metric_errors()
    assert agreement.c.metrics["disturbance_attenuation"] == pytest.approx(
        agreement.python.metrics["disturbance_attenuation"], rel=1e-9)
    mass = run(loop, scenarios.mass_change(seed=3))
    for res in (mass, agreement.c):
        assert res.status == "ok", res.message
        assert abs(res.signals["z"][-1] - 3.0) < 0.05
        assert res.metrics["max_deflection"] <= 0.35 + 1e-12
    assert 50 < agreement.c.metrics["disturbance_attenuation"] <= 100  # percent
    assert np.isnan(mass.metrics["disturbance_attenuation"])  # no disturbance, no twin
    assert np.ptp(mass.signals["mass_change"]) > 12  # the payload jumps were flown [kg]


def _agreement(c_chattering, c_iae=2.0):
    """An Agreement of two made-up runs that differ in the chattering and the IAE only."""
    scenario = scenarios.step()
    metrics = {k: 1.0 for k in METRIC_KEYS} | {"chattering": 4.07e-11, "iae": 2.0,
                                                "steady_state_error": float("nan")}
    py = RunResult("p", "lqr", scenario, "ok", metrics, {}, {})
    c = RunResult("c", "lqr", scenario, "ok", metrics | {"chattering": c_chattering,
                                                         "iae": c_iae}, {}, {})
    return Agreement("lqr", "step", TS, 10_001, {}, {}, py, c)


def test_metric_agreement_has_the_absolute_floor_and_names_the_worst_metric():
    """(Issue 23.6) Chattering at rest, 4.06e-11 against 4.07e-11 rad/s, is 2.5e-3 apart
    relative but 1e-13 absolute: within the 1e-12 floor; the summary says so and names it."""
    noise = _agreement(4.06e-11)
    assert noise.max_metric_error == pytest.approx(2.457e-3, rel=1e-3)  # the plain relative
    errors = noise.metric_errors(rtol=1e-9, atol=1e-12)
    assert errors["chattering"] == pytest.approx(1e-13 / (4.07e-11 + 1e-3), rel=1e-6)
    assert errors["steady_state_error"] == 0.0  # both NaN
    assert noise.metrics_agree() and max(errors.values()) < 1.1e-10
    assert metrics_summary(noise) == ("within 1.0e-10 (relative, absolute floor 1e-12 in each "
                                      "metric's unit; largest: chattering)")
    real = _agreement(4.06e-11, c_iae=2.0 * (1 + 3e-9))  # a real 3e-9 difference in the IAE
    assert not real.metrics_agree()
    assert real.metric_errors()["iae"] == pytest.approx(3e-9 * 2 / (2 + 1e-3), rel=1e-6)
    assert metrics_summary(real).startswith("within 3.0e-09 (relative")
    assert metrics_summary(real).endswith("largest: iae)")
    diverged = _agreement(4.06e-11)
    diverged.c.status = "diverged"
    assert not diverged.metrics_agree() and set(diverged.metric_errors().values()) == {np.inf}

# ----------------------------------------------------------------------------- the code
@needs_cc
@pytest.mark.parametrize("case", list(CASES))
def test_the_code_compiles_strictly_and_needs_only_libm(built, case, tmp_path):
    e, _, _ = built(case)
    obj = tmp_path / f"{e.name}.o"
    # the flags, and what flight-software rules often add to them
    extra = ["-pedantic", "-Wmissing-prototypes", "-Wstrict-prototypes", "-Wshadow",
             "-Wconversion", "-Wdouble-promotion", "-Wcast-qual", "-Wundef"]
    proc = subprocess.run([CC, *STRICT_FLAGS, *extra, "-O2", "-c", str(e.source), "-o",
                           str(obj)], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    includes = re.findall(r"#include\s*([<\"][^>\"]+[>\"])", e.source.read_text())
    assert sorted(set(includes)) == sorted({"<math.h>", f'"{e.name}.h"'})
    assert "#include" not in e.header.read_text()
    if shutil.which("nm"):
        undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True,
                                   text=True).stdout.split()
        undefined = {s for s in undefined if s != "U"}
        libm = {"sqrt", "fabs", "tanh", "fmin", "fmax", "exp", "log", "pow", "sin", "cos",
                "tan", "atan", "atan2", "sinh", "cosh", "floor", "ceil", "fmod", "copysign",
                "erf", "log1p", "expm1", "asin", "acos", "hypot"}
        assert undefined <= libm, undefined - libm  # no malloc, no printf: libm only


def test_unused_parameters_are_voided_and_nothing_else_changes():
    src = ("static int f(const double** arg, double** res, long long* iw, double* w, int mem) {\n"
           "  res[0][0] = arg[0][0];\n  return 0;\n}\n"
           "void g(int mem) {\n}\nint h(void) { return 1; }\n"
           "int k(int a, int b) { /* b { */ return a + \"}\"[0]; }\n")
    out = void_unused_parameters(src)
    assert "{ (void)iw; (void)w; (void)mem;\n  res[0][0]" in out
    assert "void g(int mem) { (void)mem;\n}" in out
    assert "int h(void) { return 1; }" in out
    assert "int k(int a, int b) { (void)b; /* b { */" in out
    assert void_unused_parameters(out) == out  # idempotent


def test_zero_order_hold_filters_against_the_continuous_ones_in_band():
    """What docs/export.md states: at 1 ms the held D^0.95 is 36-46 % off in [0.1, 10] rad/s
    (its direct term sees the current sample, its dynamics the held one), D^-0.05 0.1 %;
    Tustin's D^0.95 1e-5; the error grows like w^0.05 across the band."""
    err = {(a, m): sampled_filter_error(a, TS, method=m) for a in (0.95, -0.05)
           for m in ("zoh", "bilinear")}
    assert 0.45 < err[0.95, "zoh"]["relative"] < 0.46 and err[0.95, "zoh"]["dB"] > 3.2
    low = sampled_filter_error(0.95, TS, band=(0.1, 0.1001))["relative"]
    assert 0.36 < low < 0.37
    assert err[-0.05, "zoh"]["relative"] < 1.2e-3
    assert err[0.95, "bilinear"]["relative"] < 1e-5
    assert err[-0.05, "bilinear"]["relative"] < 1e-6
    assert sampled_filter_error(0.95, 5e-3, band=(1e-3, 1e3))["band"][1] == pytest.approx(
        np.pi / 5e-3)  # clipped at the Nyquist frequency


def test_identifiers_are_c_identifiers():
    assert c_identifier("afosmc_fractional.A[3,4]") == "AFOSMC_FRACTIONAL_A_3_4"
    assert c_identifier("afosmc_core.lambda1") == "AFOSMC_CORE_LAMBDA1"
    assert c_identifier("lqr.gain") == "LQR_GAIN"
    assert c_identifier("x[0]") == "X_0"


@needs_cc
def test_header_constants_and_defaults(built):
    e, ctrl, _ = built("afosmc")
    h = e.header.read_text()
    assert "#define AFOSMC_SAMPLE_TIME 0.001" in h and "#define AFOSMC_NX 68" in h
    i = e.param_index("lambda1")
    assert f"AFOSMC_P_AFOSMC_CORE_LAMBDA1 = {i}," in h and e.defaults[i] == 16.0
    assert "AFOSMC_P_AFOSMC_FRACTIONAL_A_3_3 = " in h  # the modal bank: A is diagonal
    assert ctrl.params[i] == 16.0 and e.struct_bytes()["state"] == ctypes_size(ctrl)
    assert len(set(e.param_constants)) == e.nparams
    # the work arrays are what the generated code asks for (its scalars live in locals)
    src = e.source.read_text()
    for f in ("output", "update"):
        body = re.search(rf"^int afosmc_casadi_{f}_work\([^)]*\) \{{(.*?)^\}}", src,
                         re.S | re.M).group(1)
        assert "*sz_w = 0;" in body and "*sz_iw = 0;" in body
    assert e.work == {"sz_arg": 4, "sz_res": 1, "sz_iw": 0, "sz_w": 0}
    with pytest.raises(ValueError, match="parameter 'A'"):
        e.param_index("A")


def ctypes_size(ctrl):
    import ctypes

    return ctypes.sizeof(ctrl.state)


@needs_cc
def test_generated_readme_names_every_signal_with_its_unit(built):
    for case in CASES:
        e, _, _ = built(case)
        text = e.readme.read_text()
        for signal in (*e.inputs, *e.outputs):
            unit = SIGNAL_UNITS[signal][0]
            assert re.search(rf"\| `{signal}` \| {re.escape(unit)} \|", text), (case, signal)
        assert f"{e.name}_step(&ctrl, in, out)" in text
        assert "no library but `libm`" in text
        for block, _ in discretization_of(e.continuous):
            assert f"`{block}`" in text
    text = built("afosmc")[0].readme.read_text()
    assert "zero-order hold" in text
    assert re.search(r"\| 0\.95 \| \[0\.1, 10\] \| 0\.46 \| 3\.3 \| 1\.3 \|", text)


def test_every_loop_signal_and_builtin_output_has_a_unit():
    assert set(LOOP_SIGNALS) <= set(SIGNAL_UNITS)
    for spec in CONTROLLERS.values():
        assert set(spec.factory().output_labels) <= set(SIGNAL_UNITS), spec.name


def _benchmark():
    """``benchmarks/export_c.py`` as a module (its timing program is checked here)."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "export_c.py"
    spec = importlib.util.spec_from_file_location("export_c_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@needs_cc
def test_the_benchmarks_timing_program_runs_the_step_as_the_library_does(built, tmp_path):
    e, ctrl, python = built("state-feedback")
    prog = _benchmark().timing_program(e, tmp_path / "timing.c")
    exe = tmp_path / "timing"
    proc = subprocess.run([CC, *STRICT_FLAGS, "-O2", "-I", str(e.directory), "-o", str(exe),
                           str(prog), str(e.source), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    U = controller_inputs(e, python.signals)
    U.tofile(tmp_path / "in.bin")
    run = subprocess.run([str(exe), str(tmp_path / "in.bin"), str(tmp_path / "out.bin"),
                          str(tmp_path / "dt.bin")], capture_output=True, text=True, check=True)
    stats = dict(line.split() for line in run.stdout.splitlines())
    assert int(stats["samples"]) == 10_001
    assert int(stats["sizeof_state"]) == ctypes_size(ctrl)
    out = np.fromfile(tmp_path / "out.bin").reshape(-1, e.nout)
    np.testing.assert_array_equal(out, replay(ctrl, python.signals))
    dt = np.fromfile(tmp_path / "dt.bin")
    assert dt.size == 10_001 and np.median(dt) > 0


# ----------------------------------------------------------------------------- the command
@needs_cc
def test_command_exports_with_settings_and_verifies(tmp_path, capsys):
    out = tmp_path / "stw"
    rc = main(["export", "--controller", "stwsmc", "--sample-time", "0.002", "--set",
               "lambda1=18", "--name", "stw", "--out", str(out), "--verify", "--duration", "1"])
    assert rc == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "verified on step (501 samples)" in text
    assert {p.name for p in out.iterdir()} >= {"stw.c", "stw.h", "README.md", "metadata.json"}
    h = (out / "stw.h").read_text()
    assert "#define STW_SAMPLE_TIME 0.002" in h and "stwsmc.lambda1 = 18.0" in h
    assert re.search(r"closed-loop metrics within \d\.\de[+-]\d\d \(relative, absolute floor "
                     r"1e-12 in each metric's unit(; largest: \w+)?\)", text), text


@needs_cc
def test_command_verify_of_a_loop_that_diverges_names_the_reference_options(tmp_path, capsys):
    """(Issue 23.5) The user's LQR loses the vehicle on the raw step at 0.082 s: exit 1, one
    line naming the flags that shape the reference; with them it verifies."""
    words = ["export", "--controller", USER, "--sample-time", "0.001", "--verify",
             "--duration", "1"]
    assert main([*words, "--out", str(tmp_path / "raw")]) == 1
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in captured.err, err
    assert re.search(r"the Python digital loop did not complete 'step': diverged at "
                     r"t = 0\.08\d+ s", err), err
    assert "--reference-shape septic --pitch flight-path" in err and "--reference-time" in err
    rc = main([*words, "--out", str(tmp_path / "shaped"), "--reference-shape", "septic",
               "--pitch", "flight-path"])
    assert rc == 0, capsys.readouterr().err
    assert "verified on step (1001 samples)" in capsys.readouterr().out


def test_find_compiler_is_the_deprecated_name_of_c_compiler():
    from supercav_ctrl.export import find_compiler

    with pytest.warns(DeprecationWarning, match=r"use supercav_ctrl\.engine\.c_compiler\(\)"):
        assert find_compiler() == c_compiler()


@needs_cc
def test_parameter_overrides_are_the_structs_defaults(tmp_path):
    e = export_c("stwsmc", TS, tmp_path, params={"lambda1": 18.0, "k2": 300.0})
    assert e.defaults[e.param_index("lambda1")] == 18.0 and e.defaults[e.param_index("k2")] == 300
    agreement = verify(CController(e, compile_library(e)), scenarios.step(duration=1.0))
    assert agreement.python.numerics["controller"] == "stwsmc"
    assert agreement.max_output_error <= 1e-12 and agreement.metrics_agree()
    default = run(sc.closed_loop(e.system), scenarios.step(duration=1.0))
    assert default.metrics["iae"] != pytest.approx(agreement.c.metrics["iae"], rel=1e-6)


def test_api_bad_input_raises_before_writing(tmp_path):
    out = tmp_path / "never"
    for kwargs, match in (({"controller": "nosuch"}, "unknown|FILE.py"),
                          ({"sample_time": 0.0}, "must be finite and > 0"),
                          ({"sample_time": 0.02}, "too large"),
                          ({"name": "1bad"}, "C identifier"),
                          ({"settings": {"lambda1": -1.0}}, "lambda1"),
                          ({"params": {"nosuch": 1.0}}, "'nosuch' is not a parameter")):
        args = {"controller": "stwsmc", "sample_time": TS, **kwargs}
        with pytest.raises(ValueError, match=match):
            export_c(args.pop("controller"), args.pop("sample_time"), out, **args)
        assert not out.exists()


@pytest.mark.parametrize("argv, match", [
    (["--controller", "nosuch"], "--controller 'nosuch' is unknown"),
    (["--controller", "missing_file.py:make"], "no file"),
    (["--sample-time", "0"], "must be finite and > 0"),
    (["--sample-time", "-0.001"], "must be finite and > 0"),
    (["--sample-time", "1"], f"too large: at most {MAX_SAMPLE_TIME:g} s"),
    (["--sample-time", "1ms"], "is invalid"),
    (["--sample-time", "nan"], "must be finite"),
    (["--sample-time", None], "--sample-time TS"),
    (["--out", None], "--out DIR is required"),
    (["--out", "FILE"], "is an existing file"),
    (["--out", "FILE/sub"], "cannot be created"),
    (["--name", "int"], "C identifier"),
    (["--set", "lambda1"], "NAME=VALUE"),
    (["--param", "gain"], "NAME=VALUE"),
    (["--param", "lambda1=fast"], "must be a number"),
    (["--param", "nosuch=1"], "'nosuch' is not a parameter of 'afosmc'"),
])
def test_command_bad_input_is_one_line_exit_2_and_writes_nothing(argv, match, tmp_path, capsys,
                                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("not a directory")
    opts = {"--controller": "afosmc", "--sample-time": "0.001", "--out": "out"}
    for flag, value in zip(argv[::2], argv[1::2], strict=True):
        opts[flag] = value
    words = [w for flag, value in opts.items() if value is not None for w in (flag, value)]
    before = sorted(p.name for p in tmp_path.iterdir())
    t0 = time.perf_counter()
    assert main(["export", *words]) == 2
    assert time.perf_counter() - t0 < 2.0  # refused before any work
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("supercav-ctrl export: error:"), err
    assert re.search(match, err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_command_refuses_a_directory_it_cannot_write(tmp_path, capsys, monkeypatch):
    """(Permissions cannot be taken from root, who runs some CI: the check itself is faked.)"""
    import supercav_ctrl.export.codegen as codegen

    monkeypatch.setattr(codegen.os, "access", lambda path, mode: False)
    out = tmp_path / "ro" / "afosmc"
    assert main(["export", "--sample-time", "0.001", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is not writable" in err, err
    assert not (tmp_path / "ro").exists()
