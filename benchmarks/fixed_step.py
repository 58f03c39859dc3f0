"""Fixed-step integration of the continuous AFOSMC loop against cvodes, side by side.

The 10-s raw step of the default AFOSMC (72 states; the Oustaloup bank in modal form, A
diagonal) integrated by: cvodes as the engine does (compiled to C), classical RK4 at the
1-ms recording step, and the exponential integrator ETDRK4 (Cox & Matthews: the bank's
diagonal linear part exactly, the rest by the RK4-like stages) at 2 and 2.5 ms, all from
the one compiled loop (``compile_system``) and compiled to C.  IAE is compared with cvodes
at rtol = atol = 1e-10.  ETDRK4's times do not include the dense output a 1-ms record needs
at h > 1 ms: they are a lower bound.  Writes ``benchmarks/results/fixed_step.md``/``.json``.
Usage: ``python benchmarks/fixed_step.py``.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "results"
JIT = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"]}}


def _phi(z):
    """phi_1..phi_3 of a vector z (series near 0)."""
    z = np.asarray(z, dtype=float)
    small = np.abs(z) < 1e-3
    zs = np.where(small, 1.0, z)
    e = np.exp(z)
    p1 = np.where(small, 1 + z / 2 + z**2 / 6, (e - 1) / zs)
    p2 = np.where(small, 0.5 + z / 6 + z**2 / 24, (e - 1 - z) / zs**2)
    p3 = np.where(small, 1 / 6 + z / 24 + z**2 / 120, (e - 1 - z - z**2 / 2) / zs**3)
    return e, p1, p2, p3


def main(repeat: int = 5) -> None:
    import casadi as ca

    import supercav_ctrl as sc
    from supercav_ctrl import scenarios
    from supercav_ctrl.engine.compiler import compile_system
    from supercav_ctrl.engine.runner import BufferedCall
    from supercav_ctrl.engine.simulator import get_simulator
    from supercav_ctrl.loop.reference import reference_signals
    from supercav_ctrl.model.ops import NUMPY
    from supercav_ctrl.studies.batch import METRIC_ROWS
    from supercav_ctrl.studies.metrics import iae

    scen = scenarios.step()
    loop = sc.closed_loop(sc.afosmc())
    cs = compile_system(loop)
    p = cs.pack(loop)
    nx = cs.nx
    tight = sc.simulate(loop, scen, engine="casadi", rtol=1e-10, atol=1e-10)
    iae_ref = sc.metrics.compute_metrics(tight)["iae"]
    lam = np.zeros(nx)  # the bank's diagonal linear part (modal form)
    i0 = 0  # the loop's states are its blocks' states, block after block
    for blk in loop.syslist:
        if isinstance(blk, sc.engine.compiler.ct.StateSpace) and blk.nstates:
            A = np.asarray(blk.A)
            assert np.count_nonzero(A - np.diag(np.diag(A))) == 0, "modal bank expected"
            lam[i0:i0 + blk.nstates] = np.diag(A)
        i0 += blk.nstates

    def R(tt):
        ref = np.array(reference_signals(tt, scen.reference, loop.syslist[0].V, NUMPY), float)
        env = np.array(scen.environment_signals(tt, NUMPY), float)
        return np.vstack([np.broadcast_to(ref, (7, tt.size)), np.broadcast_to(env, (3, tt.size))])

    def fixed(h, kind):
        n = int(round(scen.duration / h))
        K = 2000 if n % 2000 == 0 else n
        x = ca.SX.sym("x", nx)
        P = ca.SX.sym("p", cs.np)
        d = ca.SX.sym("d", 31)
        t, r0, rm, r1 = d[0], d[1:11], d[11:21], d[21:31]

        def f(tt, xx, rr):
            return cs.update(tt, xx, rr, P)

        if kind == "rk4":
            k1 = f(t, x, r0)
            k2 = f(t + h / 2, x + h / 2 * k1, rm)
            k3 = f(t + h / 2, x + h / 2 * k2, rm)
            k4 = f(t + h, x + h * k3, r1)
            xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        else:
            E, p1, p2, p3 = (ca.DM(v) for v in _phi(h * lam))
            E2, q1, _, _ = (ca.DM(v) for v in _phi(h / 2 * lam))
            L = ca.DM(lam)

            def N(tt, xx, rr):
                return f(tt, xx, rr) - L * xx

            nx_ = N(t, x, r0)
            a = E2 * x + h / 2 * q1 * nx_
            na = N(t + h / 2, a, rm)
            b = E2 * x + h / 2 * q1 * na
            nb = N(t + h / 2, b, rm)
            c = E2 * a + h / 2 * q1 * (2 * nb - nx_)
            nc = N(t + h, c, r1)
            xn = E * x + h * ((p1 - 3 * p2 + 4 * p3) * nx_ + 2 * (p2 - 2 * p3) * (na + nb)
                              + (4 * p3 - p2) * nc)
        y = cs.output(t, x, r0, P)[[cs.output_labels.index(r) for r in METRIC_ROWS]]
        step = ca.Function("step", [x, P, d], [xn, y], JIT)
        acc = step.mapaccum("acc", K, [0], [0])
        X0, PP, DD = ca.MX.sym("x0", nx), ca.MX.sym("p", cs.np), ca.MX.sym("d", 31, K)
        Xn, Y = acc(X0, PP, DD)
        call = BufferedCall(ca.Function("F", [X0, PP, DD], [Xn[:, -1], ca.densify(Y)]))
        ts = np.arange(n) * h
        env_mid = R(ts + h / 2)[7:]
        data = [np.vstack([ts[None], R(ts)[:7], env_mid, R(ts + h / 2)[:7], env_mid,
                           R(ts + h)[:7], env_mid])]

        def run():
            xs, Ys = np.zeros(nx), []
            for b in range(n // K):
                xs, Yb = call(xs, p, data[0][:, b * K:(b + 1) * K])
                Ys.append(Yb)
            return np.hstack(Ys)

        return run, np.arange(n) * h

    rows = []
    sim = get_simulator(loop, scen, jit=True)
    runner = sim.runner(METRIC_ROWS)
    inp = [sim.inputs(scen)]
    x0 = loop.initial_state()
    cases = [("cvodes (rtol = atol = 1e-6)", None)]
    cases += [("RK4, h = 1 ms", ("rk4", 1e-3)), ("ETDRK4, h = 2 ms", ("etd", 2e-3)),
              ("ETDRK4, h = 2.5 ms", ("etd", 2.5e-3))]
    for label, spec in cases:
        if spec is None:
            def run():
                return runner.run(x0[None], p[None], inp)[0][0]
            grid = sim.time
        else:
            run, grid = fixed(spec[1], spec[0])
        Y = run()
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            Y = run()
            times.append(time.perf_counter() - t0)
        z = Y[METRIC_ROWS.index("z")]
        err = abs(iae(grid[:z.size], z - 3.0) / iae_ref - 1)
        rows.append({"method": label, "run_ms": 1e3 * statistics.median(times),
                     "iae_rel_error": err})
        print(rows[-1], flush=True)
    OUT.mkdir(exist_ok=True)
    (OUT / "fixed_step.json").write_text(json.dumps(rows, indent=2) + "\n")
    lines = ["| method (compiled to C) | 10-s step, median [ms] | IAE rel. error vs cvodes 1e-10 |",
             "|---|---|---|"]
    lines += [f"| {r['method']} | {r['run_ms']:.1f} | {r['iae_rel_error']:.1e} |" for r in rows]
    (OUT / "fixed_step.md").write_text(
        "Generated by `python benchmarks/fixed_step.py`: the default AFOSMC on the raw 3 m step, "
        "metric outputs only, measured side by side in one run (ETDRK4 without the dense "
        "output a 1-ms record needs).\n\n" + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
