"""What each switching mode does to accuracy, chattering and run time (python-control path).

Both sliding-mode controllers on the mass-change scenario (seed 0, raw 3 m step,
planing on, limits on), for the boundary layers (continuous time, BDF) and for
a digital controller (control held per sample, plant by RK4 sub-steps) with
the boundary layer or the ideal ``sign``.  Run:
``python benchmarks/switching_modes.py`` (writes ``benchmarks/results/switching_modes.{json,md}``).
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

from supercav_ctrl import run, scenarios

OUT = Path(__file__).resolve().parent / "results"

MODES = [
    ("sat, phi = (0.2, 0.8), continuous (default)", {}),
    ("sat, phi = (0.05, 0.2), continuous", {"phi1": 0.05, "phi2": 0.2}),
    ("tanh, phi = (0.2, 0.8), continuous", {"switching": "tanh"}),
    ("sat, phi = (0.2, 0.8), digital Ts = 1 ms", {"sample_time": 1e-3}),
    ("sign, digital Ts = 1 ms", {"switching": "sign", "sample_time": 1e-3}),
    ("sign, digital Ts = 0.2 ms", {"switching": "sign", "sample_time": 2e-4}),
]


def main() -> None:
    OUT.mkdir(exist_ok=True)
    scen = scenarios.mass_change(0)
    rows = []
    for kind in ("afosmc", "stwsmc"):
        for label, opts in MODES:
            t0 = time.perf_counter()
            r = run(kind, scen, **opts)
            wall = time.perf_counter() - t0
            m = r.metrics
            rows.append({"controller": kind, "mode": label, "status": r.status,
                         "iae": m["iae"], "ise": m["ise"], "overshoot": m["overshoot"],
                         "steady_state_error": m["steady_state_error"],
                         "chattering": m["chattering"], "wall_time": wall,
                         "rhs_calls": r.numerics.get("rhs_calls")})
            print(kind, label, r.status, {k: round(v, 4) for k, v in rows[-1].items()
                                          if isinstance(v, float)}, flush=True)
    meta = {"machine": platform.platform(), "python": platform.python_version(),
            "date": time.strftime("%Y-%m-%d"), "scenario": "mass_change, seed 0"}
    (OUT / "switching_modes.json").write_text(json.dumps({"meta": meta, "rows": rows},
                                                         indent=2))
    lines = ["| controller | switching | status | IAE [m s] | SSE [%] | overshoot [%] | "
             "chattering [rad/s] | wall [s] |", "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['controller']} | {r['mode']} | {r['status']} | {r['iae']:.4g} | "
              f"{r['steady_state_error']:.3g} | {r['overshoot']:.3g} | {r['chattering']:.3g} | "
              f"{r['wall_time']:.1f} |" for r in rows]
    (OUT / "switching_modes.md").write_text(
        f"Machine: {meta['machine']}, Python {meta['python']}, {meta['date']}; "
        f"scenario {meta['scenario']}\n\n" + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
