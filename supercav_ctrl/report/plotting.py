"""Plots of closed-loop responses (matplotlib imported only here, only when called).

Functions take the signals of one or several runs (``{label: signals dict}``,
as :func:`supercav_ctrl.metrics.signals` returns), draw on given axes or new
ones, and return the figure; they never call ``show()``.  Angles are shown in
degrees, the unit people think in.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["SIGNAL_AXES", "plot_signals", "numerics_caption", "figure_paper", "sweep_figures",
           "FIGURE_METRICS"]

#: name -> (axis label, scale from SI to the plotted unit)
SIGNAL_AXES = {
    "z": ("depth z [m]", 1.0),
    "w": ("heave velocity w [m/s]", 1.0),
    "theta": ("pitch θ [deg]", 180 / math.pi),
    "q": ("pitch rate q [deg/s]", 180 / math.pi),
    "delta_e": ("fin δe [deg]", 180 / math.pi),
    "delta_c": ("cavitator δc [deg]", 180 / math.pi),
    "planing_force": ("planing force Fp [N]", 1.0),
    "mass_change": ("payload change [kg]", 1.0),
    "alpha1": ("correction α̂1 [-]", 1.0),
    "alpha2": ("correction α̂2 [-]", 1.0),
    "s1": ("s1 [m/s]", 1.0),
    "s2": ("s2 [rad/s]", 1.0),
    "dist_force": ("disturbance force [N]", 1.0),
    "depth_error": ("depth error z - z_cmd [mm]", 1000.0),
}

_STYLES = ("-", "--", "-.", ":")


def numerics_caption(numerics: dict) -> str:
    """One line stating the numerics of a result (solver, tolerances, switching, filters)."""
    if not numerics:
        return ""
    parts = []
    if numerics.get("sample_time"):
        parts.append(f"digital controller Ts = {numerics['sample_time']:g} s, "
                     f"plant RK4 x{numerics.get('substeps')}")
    else:
        parts.append(f"{numerics.get('solver')} rtol {numerics.get('rtol'):g} "
                     f"atol {numerics.get('atol'):g}")
    if numerics.get("switching"):
        bl = numerics.get("boundary_layer")
        parts.append(f"switching {numerics['switching']}"
                     + (f" phi = ({bl[0]:g}, {bl[1]:g})" if bl else ""))
    o = numerics.get("oustaloup")
    if o:
        parts.append(f"Oustaloup {o['method']} N = {o['N']} on [{o['wb']:g}, {o['wh']:g}] rad/s")
    lim = numerics.get("actuator_limits")
    if lim:
        parts.append(f"limits ±{lim[0]:g}/±{lim[1]:g} rad, {numerics.get('allocation')}")
    return "; ".join(parts)


def plot_signals(runs: dict, names, *, axes=None, title: str | None = None,
                 caption: str | None = None, reference: bool = True):
    """Panels of ``names`` (one per axis) for every run in ``runs`` (label -> signals).

    With ``reference`` the depth panel also shows the command (dotted).
    Returns the figure.
    """
    import matplotlib.pyplot as plt

    names = list(names)
    if axes is None:
        ncols = 2 if len(names) > 2 else 1
        nrows = math.ceil(len(names) / ncols)
        fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 2.6 * nrows + 0.6),
                                 squeeze=False, sharex=True)
        axes = list(axes.ravel())
    else:
        axes = list(np.ravel(axes))
        fig = axes[0].figure
    for ax, name in zip(axes, names, strict=False):
        label, scale = SIGNAL_AXES.get(name, (name, 1.0))
        for k, (run_label, sig) in enumerate(runs.items()):
            if name in sig:
                ax.plot(sig["time"], sig[name] * scale, _STYLES[k % len(_STYLES)],
                        label=run_label, lw=1.2)
        if reference and name == "z":
            first = next(iter(runs.values()))
            if "z_cmd" in first:
                ax.plot(first["time"], first["z_cmd"], ":", color="0.4", lw=1, label="command")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if name == "depth_error":  # zoom on the held depth, after the dive
            tail = [sig[name][sig["time"] >= 3.0] * scale for sig in runs.values()
                    if name in sig and np.any(sig["time"] >= 3.0)]
            if tail:
                span = max(float(np.max(np.abs(v))) for v in tail) * 1.3 or 1.0
                ax.set_ylim(-span, span)
                ax.set_title("after t = 3 s (zoom)", fontsize=8)
        if name == "z":
            ax.invert_yaxis()  # depth is down
    for ax in axes[len(names):]:
        ax.set_visible(False)
    for ax in axes[max(0, len(names) - 2):len(names)]:
        ax.set_xlabel("time [s]")
    axes[0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title, fontsize=11)
    if caption:
        fig.text(0.01, 0.005, caption, fontsize=6.5, color="0.3", ha="left", va="bottom",
                 wrap=True)
    fig.tight_layout(rect=(0, 0.04 if caption else 0, 1, 1))
    return fig


def figure_paper(number: int, runs: dict, numerics: dict, path, *, window=None):
    """Write the figure that corresponds to the paper's Fig. ``number`` to ``path``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    spec = {
        3: (["z", "w", "theta", "q"], "Fig. 3 — transient responses, 3 m step"),
        4: (["delta_e", "delta_c"], "Fig. 4 — control actions, 3 m step"),
        5: (["z", "w"], "Fig. 5 — AFOSMC for several fractional orders β"),
        6: (["planing_force", "w"], "Fig. 6 — planing force during the step"),
        7: (["z", "depth_error", "mass_change"],
            "Fig. 7 — payload changes: (a) depth, (b) payload"),
        8: (["delta_e", "delta_c"], "Fig. 8 — control actions under payload changes"),
        9: (["alpha1", "alpha2"], "Fig. 9 — adaptive correction factors (AFOSMC)"),
        10: (["z", "depth_error", "dist_force"],
             "Fig. 10 — depth under an external disturbance from t = 3 s"),
        11: (["delta_e", "delta_c"], "Fig. 11 — control actions under the disturbance"),
    }[number]
    runs = {k: dict(s, depth_error=s["z"] - s["z_cmd"]) if "z_cmd" in s else s
            for k, s in runs.items()}
    if window is not None:
        runs = {k: {n: v[(s["time"] >= window[0]) & (s["time"] <= window[1])]
                    for n, v in s.items()} for k, s in runs.items()}
    fig = plot_signals(runs, spec[0], title=spec[1], caption=numerics_caption(numerics))
    fig.savefig(path, dpi=120)
    plt.close(fig)


#: Metrics drawn by :func:`sweep_figures` (with their axis labels).
FIGURE_METRICS = (("iae", "IAE [m s]"), ("ise", "ISE [m$^2$ s]"), ("overshoot", "overshoot [%]"),
                  ("settling_time", "settling time [s]"))


def sweep_figures(table, out) -> list:
    """Metric against the axis (one axis) or heat maps (two or more: the first two axes,
    the best value over the others).  Returns the files written."""
    from pathlib import Path

    from matplotlib.figure import Figure

    out = Path(out)
    axes = table.axes
    rows = table.rows
    paths = []
    if not rows:
        return paths
    if len(axes) == 1:
        a = axes[0]
        x = np.array([r[a] for r in rows], float)
        fig = Figure(figsize=(9, 6.5), layout="constrained")
        panels = fig.subplots(2, 2, sharex=True).ravel()
        for ax, (m, label) in zip(panels, FIGURE_METRICS, strict=True):
            y = np.array([r[m] if r["status"] == "ok" else math.nan for r in rows], float)
            ax.plot(x, y, "o-", ms=3)
            bad = np.array([r["status"] != "ok" for r in rows])
            if bad.any():
                ax.plot(x[bad], np.zeros(bad.sum()), "rx", label="diverged/failed")
                ax.legend(fontsize="small")
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        for ax in panels[2:]:
            ax.set_xlabel(a)
        fig.suptitle(f"sweep over {a}")
        path = out / f"sweep_{a}.png"
        fig.savefig(path, dpi=110)
        paths.append(path)
        return paths
    a, b = axes[0], axes[1]
    xa = sorted({r[a] for r in rows})
    xb = sorted({r[b] for r in rows})
    for m, label in FIGURE_METRICS[:3]:
        Z = np.full((len(xb), len(xa)), np.nan)
        for r in rows:
            if r["status"] != "ok" or not math.isfinite(r[m]):
                continue
            i, j = xb.index(r[b]), xa.index(r[a])
            Z[i, j] = r[m] if math.isnan(Z[i, j]) else min(Z[i, j], r[m])
        fig = Figure(figsize=(7, 5.5), layout="constrained")
        ax = fig.subplots()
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


def tune_figure(result, path):
    """The start and the tuned design on the tuning scenario (from ``result.traces``):
    depth and deflections.  Returns the path, or None if no run finished."""
    from matplotlib.figure import Figure

    traces = {k: v for k, v in (result.traces or {}).items() if v and "z" in v}
    if not traces:
        return None
    fig = Figure(figsize=(8, 6), layout="constrained")
    ax_z, ax_d = fig.subplots(2, 1, sharex=True)
    for label, sig in traces.items():
        ax_z.plot(sig["time"], sig["z"], label=label)
        ax_d.plot(sig["time"], np.degrees(sig["delta_e"]), label=f"{label}: delta_e")
        ax_d.plot(sig["time"], np.degrees(sig["delta_c"]), "--", label=f"{label}: delta_c")
    ax_z.axhline(result.scenario.reference.depth, color="k", lw=0.6)
    ax_z.set_ylabel("depth z [m]")
    ax_z.invert_yaxis()
    ax_z.legend()
    ax_d.set_ylabel("deflection [deg]")
    ax_d.set_xlabel("time [s]")
    ax_d.legend(fontsize="small", ncol=2)
    ax_z.set_title(f"{result.controller} tuned for {result.objective} on {result.scenario.name}: "
                   + ", ".join(f"{k} = {v:.4g}" for k, v in result.best.items()),
                   fontsize="medium")
    fig.savefig(path, dpi=110)
    return path
