"""Latency of the Jupyter explorer (``sc.explore``): a slider move to the redrawn figure.

Run ``python benchmarks/explore_latency.py`` (``--moves N``, ``--browser``).  Prints,
measured in this one run:

1. headless: :meth:`Explorer.set` for seeded random moves of a run-time parameter
   (``lambda1``: the compiled loop's parameter, nothing rebuilt) and of a setting
   (``beta``: the controller rebuilt, the compiled simulator reused), split into the
   engine's run (``simulate``: the design point and the casadi run) and the redraw
   (``draw``: the lines updated, the figure rendered by Agg to PNG), with the medians and
   the ratio of drawing to simulating;
2. with ``--browser``: JupyterLab and headless Chromium as in
   ``tests/test_explore_browser.py`` -- the time from a key press on the beta slider
   to the new image on the page (the widget message to the kernel, the run, the PNG
   back, the browser's decoding), median of ``--moves`` single-step moves.

The machine is shared with other work: the load average is printed with the numbers.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def headless(moves: int, seed: int = 20221) -> dict:
    import supercav_ctrl as sc
    from supercav_ctrl.interactive import explore

    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    ex = explore("afosmc", "step", params=["beta", "lambda1"], threaded=False)
    first = time.perf_counter() - t0
    out = {"first_run_s": first}
    for name in ("lambda1", "beta"):
        s = ex.sliders[name]
        rows = []
        for v in rng.uniform(s.min, s.max, moves):
            t = time.perf_counter()
            ex.set(**{name: float(v)})
            rows.append((time.perf_counter() - t, ex.timing["simulate"], ex.timing["draw"]))
        total, sim, draw = (statistics.median(c) for c in zip(*rows, strict=True))
        out[name] = {"set_s": total, "simulate_s": sim, "draw_s": draw,
                     "draw_over_simulate": draw / sim, "moves": moves}
        ex.set(**{name: ex._base[name]})
    out["numerics"] = sc.plotting.numerics_caption(ex.response.numerics)
    return out


def browser(moves: int) -> dict:
    spec = importlib.util.spec_from_file_location("explore_browser",
                                                  ROOT / "tests" / "test_explore_browser.py")
    tb = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tb)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        tb.write_notebook(root / "explore.ipynb")
        with tb.jupyter_lab(root) as (base, token), tb.chromium(root / "profile") as (page, _):
            tb.open_explorer(page, base, token, "explore.ipynb")
            times = []
            for _ in range(moves):
                page.locator(tb.HANDLE).focus()
                times.append(tb.move_and_time(page, lambda: page.keyboard.press("ArrowRight")))
    return {"key_to_redraw_median_s": statistics.median(times),
            "key_to_redraw_min_s": min(times), "key_to_redraw_max_s": max(times),
            "moves": moves}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--moves", type=int, default=20, help="slider moves per measurement")
    p.add_argument("--browser", action="store_true",
                   help="also measure in JupyterLab with headless Chromium")
    args = p.parse_args(argv)
    print(f"load average before: {os.getloadavg()}")
    h = headless(args.moves)
    print(f"first run (compile or cache, simulate, draw): {h['first_run_s']:.3f} s")
    for name in ("lambda1", "beta"):
        r = h[name]
        print(f"{name:>8}: set() median {r['set_s'] * 1e3:7.1f} ms = simulate "
              f"{r['simulate_s'] * 1e3:6.1f} ms + draw {r['draw_s'] * 1e3:6.1f} ms "
              f"(draw/simulate {r['draw_over_simulate']:.1f}x, {r['moves']} moves)")
    print(f"numerics: {h['numerics']}")
    if args.browser:
        b = browser(min(args.moves, 10))
        print(f" browser: key press -> new image median {b['key_to_redraw_median_s'] * 1e3:.0f}"
              f" ms (min {b['key_to_redraw_min_s'] * 1e3:.0f}, max "
              f"{b['key_to_redraw_max_s'] * 1e3:.0f}, {b['moves']} moves); "
              f"{b['key_to_redraw_median_s'] / h['beta']['set_s']:.2f}x the headless set()")
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
