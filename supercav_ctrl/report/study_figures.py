"""Figures of studies, drawn from their result data (matplotlib imported only when called).

* sweeps: :func:`sweep_figures` (a metric against the axis, or heat maps);
* robustness: :func:`plot_robust_distribution` (histograms with the requirement),
  :func:`plot_robust_scatter` (a metric against an uncertain name), and
  :func:`robust_figures`, which writes both for every metric of
  :func:`robust_metrics`;
* actuator authority: :func:`authority_figure` (the metrics against the deflection
  limit, with the paper's Table 1).

The file writers (:func:`sweep_figures`, :func:`robust_figures`,
:func:`authority_figure`, used by the command line, and the figures of ``fractional``
and ``bifurcation``) draw on a ``matplotlib.figure.Figure`` that pyplot does not keep
(:func:`file_figure`).  The robustness plots draw on
given axes and return them; given none, they create their figure through pyplot, so
that a notebook shows it.  All are importable from :mod:`.plotting` (``sc.plotting``)
too.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..runs.columns import describe

__all__ = ["FIGURE_METRICS", "sweep_figures", "robust_metrics",
           "plot_robust_distribution", "plot_robust_scatter", "robust_figures",
           "authority_figure"]


def file_figure(figsize, *grid, **subplots):
    """A figure for a file (a ``matplotlib.figure.Figure`` that pyplot does not keep, laid out
    constrained) and its axes, ``fig.subplots(*grid, **subplots)``."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(*grid, **subplots)


# ----------------------------------------------------------------------------- sweeps
#: Metrics drawn by :func:`sweep_figures` (with their axis labels).
FIGURE_METRICS = (("iae", "IAE [m s]"), ("ise", "ISE [m$^2$ s]"), ("overshoot", "overshoot [%]"),
                  ("settling_time", "settling time [s]"))


def _against(ax, x, rows, metric: str, *, color: str = "C0", label: str | None = None) -> None:
    """``metric`` of ``rows`` against ``x``, points joined (a gap where a run did not finish),
    and the runs that did not finish as crosses on the bottom edge (no value to draw)."""
    y = np.array([r[metric] if r["status"] == "ok" else math.nan for r in rows], float)
    ax.plot(x, y, "o-", ms=3, color=color, label=label)
    bad = np.array([r["status"] != "ok" for r in rows])
    if bad.any():
        ax.plot(x[bad], np.full(bad.sum(), 0.03), "x", color=color, ms=7,
                transform=ax.get_xaxis_transform(),
                label=f"{label}: did not finish" if label else "did not finish")


def sweep_figures(table, out) -> list:
    """Metric against the axis (one axis) or heat maps (two or more: the first two axes,
    the best value over the others).  Returns the files written."""
    out = Path(out)
    axes = table.axes
    rows = table.rows
    if not rows:
        return []
    if len(axes) == 1:
        a = axes[0]
        x = np.array([r[a] for r in rows], float)
        fig, panels = file_figure((9, 6.5), 2, 2, sharex=True)
        for ax, (m, label) in zip(panels.flat, FIGURE_METRICS, strict=True):
            _against(ax, x, rows, m)
            if any(r["status"] != "ok" for r in rows):
                ax.legend(fontsize="small")
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        for ax in panels[1]:  # the bottom row
            ax.set_xlabel(a)
        fig.suptitle(f"sweep over {a}")
        path = out / f"sweep_{a}.png"
        fig.savefig(path, dpi=110)
        return [path]
    a, b = axes[0], axes[1]
    paths = []
    xa = sorted({r[a] for r in rows})
    xb = sorted({r[b] for r in rows})
    for m, label in FIGURE_METRICS[:3]:
        done = [r for r in rows if r["status"] == "ok" and math.isfinite(r[m])]
        Z = np.full((len(xb), len(xa)), np.nan)  # the best of each cell (fmin skips nan)
        np.fmin.at(Z, ([xb.index(r[b]) for r in done], [xa.index(r[a]) for r in done]),
                   [r[m] for r in done])
        fig, ax = file_figure((7, 5.5))
        im = ax.imshow(Z, origin="lower", aspect="auto", interpolation="nearest",
                       cmap="viridis")
        ax.set_xticks(range(len(xa)), [f"{v:.3g}" for v in xa], rotation=45, fontsize="small")
        ax.set_yticks(range(len(xb)), [f"{v:.3g}" for v in xb], fontsize="small")
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        fig.colorbar(im, ax=ax, label=label)
        rest = [n for n in axes if n not in (a, b)]
        ax.set_title(f"{m} (blank: diverged or failed)"
                     + (f"; best over {', '.join(rest)}" if rest else ""), fontsize="medium")
        path = out / f"heatmap_{m}.png"
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths


# ----------------------------------------------------------------------------- robustness
def robust_metrics(result) -> list[str]:
    """Metrics a robustness study's figures show: each applicable requirement's, the
    worst-case metric, and IAE."""
    out = [r["metric"] for r in result.requirements if r["applicable"]]
    if result.worst is not None:
        out.append(result.worst["metric"])
    out.append("iae")
    return list(dict.fromkeys(out))


def _requirement_of(result, metric):
    return next((r for r in result.requirements if r["metric"] == metric), None)


def plot_robust_distribution(results, metric: str, *, ax=None, bins: int = 30):
    """Histogram of ``metric`` over the finished samples of one or several robustness
    studies (``{label: RobustResult}`` or one result), with the requirement's threshold
    and the probability of meeting it.  Samples that did not finish, and infinite
    values (a settling that never came), are counted in the legend, not drawn.
    Returns the axes."""
    if not isinstance(results, dict):
        results = {results.controller: results}
    if ax is None:  # through pyplot: a notebook shows it
        import matplotlib.pyplot as plt

        ax = plt.subplots(figsize=(5, 3.4), layout="constrained")[1]
    values = {label: np.array([r[metric] for r in res.rows if r["status"] == "ok"], float)
              for label, res in results.items()}
    finite = np.concatenate([v[np.isfinite(v)] for v in values.values()] or [np.zeros(0)])
    edges = np.histogram_bin_edges(finite, bins=bins) if finite.size else bins
    for k, (label, v) in enumerate(values.items()):
        unfinished = len(results[label].rows) - v.size
        req = _requirement_of(results[label], metric)
        text = label
        if req is not None and req["probability"] is not None:
            lo, hi = req["interval"]
            text += (f": P({req['test']} {req['threshold']:g}) = {req['probability']:.2f} "
                     f"[{lo:.2f}, {hi:.2f}]")
        extra = [f"{n} {what}" for n, what in ((unfinished, "not finished"),
                                               (int(np.isinf(v).sum()), "infinite")) if n]
        if extra:
            text += " (" + ", ".join(extra) + ")"
        fv = v[np.isfinite(v)]
        if fv.size:
            ax.hist(fv, bins=edges, alpha=0.55, label=text, color=f"C{k}")
        else:
            ax.plot([], [], label=text, color=f"C{k}")
    req = _requirement_of(next(iter(results.values())), metric)
    if req is not None:
        ax.axvline(req["threshold"], color="k", ls="--", lw=1,
                   label=f"requirement {req['test']} {req['threshold']:g}")
    ax.set_xlabel(_with_unit(metric))
    ax.set_ylabel("samples")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    return ax


def plot_robust_scatter(result, metric: str, name: str, *, ax=None):
    """``metric`` of every sample against the uncertain ``name``: passes and fails of the
    metric's requirement in two colours, samples that did not finish as red crosses on
    the top edge, the worst case as a star.  Returns the axes."""
    if ax is None:  # through pyplot: a notebook shows it
        import matplotlib.pyplot as plt

        ax = plt.subplots(figsize=(4, 3), layout="constrained")[1]
    req = _requirement_of(result, metric)
    x = np.array([r[name] for r in result.rows], float)
    y = np.array([r[metric] for r in result.rows], float)
    ok = np.array([r["status"] == "ok" for r in result.rows])
    col = np.array([r.get(f"pass_{req['requirement']}") if req else "n/a"
                    for r in result.rows], object)
    finite = ok & np.isfinite(y)
    for cell, color in (("pass", "C2"), ("fail", "C3"), ("n/a", "C0")):
        m = finite & (col == cell)
        if m.any():
            ax.plot(x[m], y[m], ".", ms=3, color=color,
                    label=f"{req['requirement']}: {cell} ({m.sum()})" if req else None)
    top = np.nanmax(y[finite]) if finite.any() else 1.0
    m = ~ok | (ok & np.isinf(y))
    if m.any():
        ax.plot(x[m], np.full(m.sum(), top), "x", color="red", ms=5,
                label="not finished / infinite")
    if req is not None:
        ax.axhline(req["threshold"], color="k", ls="--", lw=0.8,
                   label=f"{req['test']} {req['threshold']:g} {req['unit']}")
    w = result.worst
    if w is not None and w["metric"] == metric and math.isfinite(w[metric]):
        ax.plot([w[name]], [w[metric]], "*", color="k", ms=10, label="worst case")
    ax.set_xlabel(_with_unit(name))
    ax.set_ylabel(_with_unit(metric))
    ax.grid(True, alpha=0.3)
    return ax


def _with_unit(name: str) -> str:
    """An axis label: the name and its unit, where the toolbox knows it."""
    try:
        unit = describe(name)["unit"]
    except KeyError:  # a parameter of a user's controller: its author's unit
        return name
    return f"{name} [{unit}]" if unit not in ("-", "text") else name


def robust_figures(result, out) -> list:
    """``distributions.png`` (each metric's histogram with its requirement) and
    ``scatter.png`` (each metric against each uncertain name) of a robustness study.
    Returns the files written."""
    out = Path(out)
    metrics = robust_metrics(result)
    if not result.rows:
        return []
    ncol = min(3, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig, axes = file_figure((5.2 * ncol, 3.4 * nrow), nrow, ncol, squeeze=False)
    for ax, m in zip(axes.flat, metrics, strict=False):
        plot_robust_distribution(result, m, ax=ax)
    for ax in axes.flat[len(metrics):]:
        ax.set_visible(False)
    fig.suptitle(f"{result.controller} on {result.scenario.name}: {len(result.rows)} samples "
                 f"over " + ", ".join(result.names))
    fig.savefig(out / "distributions.png", dpi=100)
    names = result.names
    fig, grid = file_figure((3.3 * len(names) + 0.5, 2.4 * len(metrics) + 0.5),
                            len(metrics), len(names), squeeze=False)
    for i, m in enumerate(metrics):
        for j, n in enumerate(names):
            plot_robust_scatter(result, m, n, ax=grid[i, j])
            if j:
                grid[i, j].set_ylabel("")
            if i < len(metrics) - 1:
                grid[i, j].set_xlabel("")
    for row in grid:  # each metric's requirement, threshold, and what did not finish
        if row[0].get_legend_handles_labels()[0]:
            row[0].legend(fontsize=6)
    fig.suptitle(f"{result.controller} on {result.scenario.name} (dashed: requirement)",
                 fontsize="medium")
    fig.savefig(out / "scatter.png", dpi=90)
    return [out / "distributions.png", out / "scatter.png"]


# ----------------------------------------------------------------------------- authority
def authority_figure(rows, path, *, verified=None, reach=None):
    """IAE, ISE, settling time and overshoot of each controller against the deflection
    limit (rows of :func:`~supercav_ctrl.studies.experiments.authority_table`), with the
    paper's Table 1 IAE and ISE as dashed lines; ``verified`` ``{(controller, delta_max):
    metrics}`` from python-control as open circles.  Returns the path."""
    fig, panels = file_figure((10, 7), 2, 2, sharex=True)
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    largest = max(r["delta_max"] for r in rows)
    labels = dict(FIGURE_METRICS, settling_time="settling time (2 %) [s]")
    for ax, m in zip(panels.flat, ("iae", "ise", "settling_time", "overshoot"), strict=True):
        for k, c in enumerate(controllers):
            sel = sorted((r for r in rows if r["controller"] == c), key=lambda r: r["delta_max"])
            _against(ax, np.array([r["delta_max"] for r in sel]), sel, m, color=f"C{k}",
                     label=c)
            paper = sel[0].get(f"paper_{m}", math.nan) if sel else math.nan
            if isinstance(paper, float) and math.isfinite(paper):
                ax.axhline(paper, color=f"C{k}", ls="--", lw=0.9, label=f"{c}: paper Table 1")
            for (vc, vd), vm in (verified or {}).items():
                if vc == c and math.isfinite(vm.get(m, math.nan)):
                    ax.plot([vd], [vm[m]], "o", mfc="none", mec="k", ms=8)
        ax.axvspan(0.5, largest, color="0.95", zorder=0)
        ax.set_ylabel(labels[m])
        ax.set_xscale("log")
        ticks = [t for t in (0.35, 0.5, 1.0, 2.0, 3.0, 5.0) if t <= largest]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.minorticks_off()
        ax.grid(True, alpha=0.3)
    fig.supxlabel("deflection limit of both surfaces ±δmax [rad], log scale (shaded: beyond "
                  "0.5 rad, where linear lift is not credible)", fontsize=9)
    panels[0, 0].legend(fontsize=7)
    if any(verified or {}):
        panels[0, 1].plot([], [], "o", mfc="none", mec="k", label="python-control")
        panels[0, 1].legend(fontsize=7)
    fig.suptitle("Actuator authority: raw 3 m step, planing on, the paper's gains")
    fig.savefig(path, dpi=110)
    return path
