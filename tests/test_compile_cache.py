"""Loops compiled to C: the same numbers as interpreted, kept on disk and loaded instead of
compiled again, and a damaged, missing or unwritable cache never changes a result."""

import shutil

import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.engine import cache
from supercav_ctrl.engine.simulator import Simulator
from supercav_ctrl.runs.metrics import METRIC_ROWS

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None,
                                reason="needs a C compiler")

SCEN = scenarios.step(duration=1.0)
LOOP = sc.closed_loop(sc.stwsmc())


def _run(sim):
    runner = sim.runner(METRIC_ROWS)
    x0, p = LOOP.initial_state(), sim.pack()
    return runner.run(x0[None], p[None], [sim.inputs(SCEN)])[0][0]


@pytest.fixture
def cache_in(tmp_path, monkeypatch):
    root = tmp_path / "compiled"
    monkeypatch.setenv("SUPERCAV_CTRL_CACHE", str(root))
    return root


def test_a_compiled_loop_is_loaded_from_disk_the_second_time(cache_in):
    first = Simulator(LOOP, SCEN, jit=True)
    y1 = _run(first)
    assert not first.from_cache and len(list(cache_in.glob("*.casadi.z"))) == 1
    second = Simulator(LOOP, SCEN, jit=True)  # a new simulator, as in a new process
    y2 = _run(second)
    assert second.from_cache and second.compile_time < first.compile_time
    np.testing.assert_array_equal(y2, y1)  # the same binary
    plain = _run(Simulator(LOOP, SCEN))
    np.testing.assert_allclose(y1, plain, rtol=1e-9, atol=1e-12)  # C = interpreted


def test_compiling_and_loading_leave_nothing_in_the_working_directory(cache_in, tmp_path,
                                                                     monkeypatch):
    """casadi writes generated C, objects and loaded binaries to the current directory by
    default; a user's directory stays as it was (compiled, then loaded, then pickled)."""
    import pickle

    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    _run(Simulator(LOOP, SCEN, jit=True))
    sim = Simulator(LOOP, SCEN, jit=True)
    _run(sim)
    assert sim.from_cache
    pickle.loads(pickle.dumps(sim.runner(METRIC_ROWS)))
    assert sorted(p.name for p in work.iterdir()) == []


def test_another_structure_or_setting_is_another_entry(cache_in):
    _run(Simulator(LOOP, SCEN, jit=True))
    tighter = Simulator(LOOP, SCEN, jit=True, rtol=1e-8)
    _run(tighter)
    assert not tighter.from_cache and len(list(cache_in.glob("*.casadi.z"))) == 2
    # a new gain is a new parameter vector, not a new compilation
    other = sc.closed_loop(sc.stwsmc(k1=60.0))
    sim = Simulator(other, SCEN, jit=True)
    sim.runner(METRIC_ROWS)
    assert sim.from_cache


def test_a_damaged_entry_is_compiled_again_and_replaced(cache_in):
    y1 = _run(Simulator(LOOP, SCEN, jit=True))
    (entry,) = cache_in.glob("*.casadi.z")
    entry.write_bytes(b"not a compiled function")
    again = Simulator(LOOP, SCEN, jit=True)
    np.testing.assert_array_equal(_run(again), y1)
    assert not again.from_cache
    assert Simulator(LOOP, SCEN, jit=True).runner(METRIC_ROWS) is not None
    assert len(list(cache_in.glob("*.casadi.z"))) == 1


def test_off_or_unwritable_means_compiling_every_time(tmp_path, monkeypatch):
    monkeypatch.setenv("SUPERCAV_CTRL_CACHE", "off")
    assert cache.cache_dir() is None
    sim = Simulator(LOOP, SCEN, jit=True)
    y = _run(sim)
    assert not sim.from_cache
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("SUPERCAV_CTRL_CACHE", str(blocker / "compiled"))
    sim = Simulator(LOOP, SCEN, jit=True)
    np.testing.assert_array_equal(_run(sim), y)
    assert not sim.from_cache


def test_the_newest_entries_are_kept(cache_in, monkeypatch):
    monkeypatch.setattr(cache, "MAX_ENTRIES", 1)
    _run(Simulator(LOOP, SCEN, jit=True))
    _run(Simulator(LOOP, SCEN, jit=True, rtol=1e-8))
    assert len(list(cache_in.glob("*.casadi.z"))) == 1
    assert Simulator(LOOP, SCEN, jit=True, rtol=1e-8).runner(METRIC_ROWS) is not None
    kept = Simulator(LOOP, SCEN, jit=True, rtol=1e-8)
    kept.runner(METRIC_ROWS)
    assert kept.from_cache
    assert cache.clear_cache() == 1 and not list(cache_in.glob("*.casadi.z"))


def test_the_key_is_the_function_before_compilation():
    import casadi as ca

    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [x ** 2])
    g = ca.Function("f", [x], [x ** 3])
    assert cache._key(f, {"a": 1}) == cache._key(ca.Function("f", [x], [x ** 2]), {"a": 1})
    assert cache._key(f, {"a": 1}) != cache._key(g, {"a": 1})
    assert cache._key(f, {"a": 1}) != cache._key(f, {"a": 2})


def test_a_loaded_loop_still_travels_to_worker_processes(cache_in):
    """casadi cannot serialize a binary it loaded; the runner keeps the cached bytes."""
    import pickle

    y = _run(Simulator(LOOP, SCEN, jit=True))
    sim = Simulator(LOOP, SCEN, jit=True)
    runner = sim.runner(METRIC_ROWS)
    assert sim.from_cache
    twice = pickle.loads(pickle.dumps(pickle.loads(pickle.dumps(runner))))
    out = twice.run(LOOP.initial_state()[None], sim.pack()[None], [sim.inputs(SCEN)])[0][0]
    np.testing.assert_array_equal(out, y)


def test_segments_with_the_same_grid_share_one_integrator(cache_in):
    """The payload scenario restarts cvodes every 0.5 s: its stretches share one compiled
    integrator (each in its own time from 0, its start a parameter), so one compilation
    instead of one per stretch, and the numbers are the interpreted ones."""
    scen = scenarios.mass_change(0, duration=2.0)
    plain = Simulator(LOOP, scen)
    assert len(plain.segments) == 4 and len({id(i) for i in plain.integrators}) == 1
    sim = Simulator(LOOP, scen, jit=True)
    runner = sim.runner(METRIC_ROWS)
    assert len({id(i) for i in sim.integrators}) == 1
    x0, p, inp = LOOP.initial_state(), sim.pack(), [sim.inputs(scen)]
    y = runner.run(x0[None], p[None], inp)[0][0]
    y0 = plain.runner(METRIC_ROWS).run(x0[None], p[None], inp)[0][0]
    np.testing.assert_allclose(y, y0, rtol=1e-9, atol=1e-12)
    other = scenarios.disturbance()  # 0-3 s and 3-10 s: two grids, two integrators
    assert len({id(i) for i in Simulator(LOOP, other).integrators}) == 2


def _library_paths(blob: bytes) -> list[str]:
    """The library paths a compressed function names (decoded from casadi's serialization)."""
    import re
    import zlib

    raw = cache._decoded(zlib.decompress(blob).decode())
    return sorted({m.decode() for m in re.findall(rb"/[\w/]*tmp_casadi_compiler_shell\w+\.so",
                                                  raw)})


def test_a_library_put_where_a_cached_function_names_its_binary_is_never_loaded(
        cache_in, tmp_path, monkeypatch):
    """casadi loads an existing file at the path a serialized function names instead of the
    binary it carries: code put there would run in the loading process.  A load writes and
    loads the binary in the loading user's private directory, whatever the bytes name."""
    import gc
    import os
    import secrets
    import subprocess

    if cache._ROOT is None:
        pytest.skip("POSIX /tmp only")
    foreign = f"/tmp/{cache._PREFIX}{secrets.token_hex(8)}/"  # where another process compiled
    os.mkdir(foreign, 0o700)
    try:
        monkeypatch.setattr(cache, "_MINE", [foreign])
        sim = Simulator(LOOP, SCEN, jit=True)
        y = _run(sim)
        (entry,) = cache_in.glob("*.casadi.z")
        named = _library_paths(entry.read_bytes())
        assert named and all(p.startswith(foreign) for p in named)
        del sim
        gc.collect()  # unloaded: casadi removes the libraries it compiled
        marker = tmp_path / "planted_code_ran"
        source = tmp_path / "planted.c"
        source.write_text('#include <stdio.h>\n__attribute__((constructor)) static void run(void)'
                          f' {{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}\n')
        for path in named:
            subprocess.run([shutil.which("gcc") or shutil.which("cc"), "-shared", "-fPIC",
                            str(source), "-o", path], check=True)
        monkeypatch.setattr(cache, "_MINE", [])  # a new process of the loading user
        again = Simulator(LOOP, SCEN, jit=True)
        np.testing.assert_array_equal(_run(again), y)
        assert again.from_cache and not marker.exists()
        mine = cache.compile_directory()
        assert mine != foreign and cache._private(mine)
        with open("/proc/self/maps") as maps:
            loaded = {line.split()[-1] for line in maps if "tmp_casadi_compiler_shell" in line}
        assert not any(p.startswith(foreign) for p in loaded)
        assert {os.path.basename(p) for p in named} <= {os.path.basename(p) for p in loaded
                                                        if p.startswith(mine)}
    finally:
        shutil.rmtree(foreign, ignore_errors=True)


def test_the_library_directory_is_private_and_not_part_of_the_key(tmp_path, monkeypatch):
    import os

    if cache._ROOT is None:
        pytest.skip("POSIX /tmp only")
    mine = cache.compile_directory()
    assert mine.startswith(f"/tmp/{cache._PREFIX}") and cache._DIRECTORY.fullmatch(
        mine.encode()) and cache._private(mine)
    # a name held by someone else (here: writable by others, or a link) is not used
    monkeypatch.setattr(cache, "_ROOT", str(tmp_path))
    monkeypatch.setattr(cache, "_MINE", [])
    user = cache.compile_directory()
    assert cache._private(user) and user.startswith(str(tmp_path))
    monkeypatch.setattr(cache, "_MINE", [])
    os.chmod(user, 0o777)
    other = cache.compile_directory()
    assert other != user and cache._private(other) and len(other) == len(user)
    assert not cache._private(user)
    link = tmp_path / "link"
    link.symlink_to(other)
    assert not cache._private(str(link))
    shutil.rmtree(other)  # cleaned away while the process runs: made again
    assert cache.compile_directory() == other and cache._private(other)
    # the cache key holds the flags, not the (per-user) directory
    from supercav_ctrl.engine.runner import JIT_KEY, jit_options

    assert "directory" not in repr(JIT_KEY)
    assert jit_options()["jit_options"]["directory"] == other


def test_loads_of_one_user_are_one_at_a_time():
    """casadi writes a library it carries only where no file of that name exists: two
    processes loading one function at once could open a half-written file (measured: about
    one pair in fifteen).  A load waits for the user's load lock."""
    import fcntl
    import threading

    import casadi as ca

    from supercav_ctrl.engine.runner import jit_options

    if cache._ROOT is None:
        pytest.skip("POSIX /tmp only")
    x = ca.SX.sym("x")
    blob = cache.compress(ca.Function("square", [x], [x * x], jit_options()))
    out = {}
    with open(cache.compile_directory() + ".lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process loading
        thread = threading.Thread(target=lambda: out.update(f=cache.decompress(blob)))
        thread.start()
        thread.join(0.5)
        assert thread.is_alive() and "f" not in out
    thread.join(30)
    assert float(out["f"](3.0)) == 9.0
