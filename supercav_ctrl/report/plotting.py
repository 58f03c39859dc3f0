"""Every figure of the toolbox, drawn from data (matplotlib imported only when called).

* responses: :func:`plot_loop_response` (what ``resp.plot()`` draws, through
  python-control's ``time_response_plot``), :func:`plot_response` (a paper-style
  figure of any response or responses, with the numerics caption),
  :func:`plot_signals` (panels of signal dicts), :func:`figure_paper` (the
  paper's figures, written to files);
* :func:`plot_bode_vs_ideal` (an Oustaloup filter against (j omega)^alpha),
  :func:`plot_bifurcation` (``BifurcationResult.plot``), the robustness
  histograms and scatter plots;
* file writers for the command line: :func:`sweep_figures`, :func:`tune_figure`,
  :func:`robust_figures`, :func:`authority_figure`.

Functions that draw on given axes return their artists (or axes); given none,
they create their figure through pyplot, so that a notebook shows it, and
return it (or artists whose ``figure`` it is).  They never call ``show()``.
The file writers draw on a ``matplotlib.figure.Figure`` that pyplot does not
keep.  Angles are shown in degrees, the unit people think in.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["SIGNAL_AXES", "RESPONSE_PANELS", "ENVIRONMENT_PANELS", "PAPER_FIGURES",
           "FIGURE_METRICS", "response_panels", "plot_loop_response", "plot_response",
           "plot_signals", "payload_schedule", "numerics_caption", "oustaloup_caption",
           "figure_paper", "plot_bode_vs_ideal", "plot_bifurcation", "sweep_figures",
           "tune_figure", "robust_metrics", "plot_robust_distribution", "plot_robust_scatter",
           "robust_figures", "authority_figure"]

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
    "dist_moment": ("disturbance moment [N m]", 1.0),
    "depth_error": ("depth error z - z_cmd [mm]", 1000.0),
    "z_ref": ("depth reference z_ref [m]", 1.0),
    "z_cmd": ("depth command z_cmd [m]", 1.0),
    "theta_ref": ("pitch reference θ_ref [deg]", 180 / math.pi),
    "delta_e_cmd": ("fin command δe_cmd [deg]", 180 / math.pi),
    "delta_c_cmd": ("cavitator command δc_cmd [deg]", 180 / math.pi),
    "e1": ("depth tracking error e1 [m]", 1.0),
    "e2": ("pitch tracking error e2 [deg]", 180 / math.pi),
}

#: Panels of a closed-loop response (:meth:`~supercav_ctrl.LoopResponse.plot`,
#: :func:`plot_response`): the loop's signal first, then what it follows (grey).
RESPONSE_PANELS = (("z", "z_ref", "z_cmd"), ("theta", "theta_ref"), ("w",), ("q",),
                   ("delta_e", "delta_e_cmd"), ("delta_c", "delta_c_cmd"), ("planing_force",))

#: Panels added when the scenario has them (the signal is not zero throughout).
ENVIRONMENT_PANELS = (("mass_change",), ("dist_force",), ("dist_moment",))

#: Legend names and line styles of what a panel's signal follows: the scenario's references
#: (grey, drawn once for responses that share them) and the controller's commands (dashed,
#: in the colour of their response).
_FOLLOWED = {"z_ref": ("reference z_ref", "--"), "z_cmd": ("command z_cmd", ":"),
             "theta_ref": ("reference θ_ref", "--"), "delta_e_cmd": ("command δe_cmd", "--"),
             "delta_c_cmd": ("command δc_cmd", "--")}
_REFERENCES = ("z_ref", "z_cmd", "theta_ref")

#: Legend names of the loop's signals.
_SYMBOLS = {"theta": "θ", "delta_e": "δe", "delta_c": "δc", "planing_force": "Fp",
            "mass_change": "Δm", "dist_force": "F_dist", "dist_moment": "M_dist"}

_STYLES = ("-", "--", "-.", ":")


def oustaloup_caption(o: dict) -> str:
    """The Oustaloup settings of a result (``OustaloupSettings.as_dict()`` and its form) in a
    few words: ``Oustaloup N = 5 on [0.001, 1000] rad/s``; the refined method and a form
    other than the controllers' (:data:`~supercav_ctrl.CONTROLLER_OUSTALOUP`) are named."""
    from ..fractional import CONTROLLER_OUSTALOUP

    if o.get("method", "oustaloup") == "refined":
        text = f"refined Oustaloup (b = {o['b']:g}, d = {o['d']:g})"
    else:
        text = "Oustaloup"
    text += f" N = {o['N']} on [{o['wb']:g}, {o['wh']:g}] rad/s"
    form = o.get("form")
    if form is not None and form != CONTROLLER_OUSTALOUP.form:
        text += f", {form} form"
    return text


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
        parts.append(oustaloup_caption(o))
    lim = numerics.get("actuator_limits")
    if lim:
        parts.append(f"limits ±{lim[0]:g}/±{lim[1]:g} rad, {numerics.get('allocation')}")
    return "; ".join(parts)


def payload_schedule(scenario, window=None) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's payload schedule as the corners of a ``steps-post`` line: times [s]
    (0, each change, the end) and the payload change from each on [kg]; within
    ``window`` (t0, t1) if given."""
    t0, t1 = (0.0, scenario.duration) if window is None else map(float, window)
    times, values = [t0], [0.0]
    for tk, dmk in scenario.mass_schedule:
        if tk <= t0:
            values[0] = float(dmk)
        elif tk < t1:
            times.append(float(tk))
            values.append(float(dmk))
    times.append(t1)
    values.append(values[-1])
    return np.array(times), np.array(values)


def plot_signals(runs: dict, names, *, axes=None, title: str | None = None,
                 caption: str | None = None, reference: bool = True, scenario=None,
                 window=None):
    """Panels of ``names`` (one per axis) for every run in ``runs`` (label -> signals).

    With ``reference`` the depth panel also shows the command (dotted).  With
    a ``scenario`` that changes the payload, the ``mass_change`` panel shows
    its schedule (:func:`payload_schedule`, within ``window``) once instead of
    each run's record.  Returns the figure.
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
    schedule = scenario is not None and bool(scenario.mass_schedule)
    for ax, name in zip(axes, names, strict=False):
        label, scale = SIGNAL_AXES.get(name, (name, 1.0))
        if name == "mass_change" and schedule:
            ts, dm = payload_schedule(scenario, window)
            ax.plot(ts, dm, drawstyle="steps-post", color="k", lw=1.2,
                    label="payload schedule", gid="payload_schedule")
            ax.legend(fontsize=8, loc="best")
        for k, (run_label, sig) in enumerate(runs.items()):
            if name == "mass_change" and schedule:
                break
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
        ax.xaxis.set_tick_params(labelbottom=True)  # also above a hidden panel
    axes[0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title, fontsize=11)
    if caption:
        fig.text(0.01, 0.005, caption, fontsize=6.5, color="0.3", ha="left", va="bottom",
                 wrap=True)
    fig.tight_layout(rect=(0, 0.04 if caption else 0, 1, 1))
    return fig


def response_panels(sig: dict, signals=None) -> list[tuple[str, ...]]:
    """The panels of a response's figure (tuples of signal names) from its signals.

    ``signals`` None: :data:`RESPONSE_PANELS` and the :data:`ENVIRONMENT_PANELS`
    whose signal is not zero; a name picks its panel (``"delta_e"``: the fin
    and its command), a tuple of names is one panel.
    """
    from ..model.errors import InputError

    by_first = {p[0]: p for p in (*RESPONSE_PANELS, *ENVIRONMENT_PANELS)}
    if signals is None:
        chosen = [p for p in RESPONSE_PANELS if p[0] in sig]
        chosen += [p for p in ENVIRONMENT_PANELS if p[0] in sig and np.any(sig[p[0]] != 0)]
    else:
        if isinstance(signals, str):
            signals = [signals]
        chosen = []
        for item in signals:
            if isinstance(item, str):
                if item not in sig:
                    raise InputError(f"signals: {item!r} is not a signal of the response; "
                                     f"signals: {', '.join(k for k in sig if k != 'time')}")
                chosen.append(by_first.get(item, (item,)))
            else:
                panel = tuple(item)
                missing = [n for n in panel if n not in sig]
                if not panel or missing:
                    raise InputError(f"signals: the panel {panel!r} names no signal or "
                                     f"{', '.join(map(repr, missing))}, not signals of the "
                                     f"response")
                chosen.append(panel)
    return [tuple(n for n in p if n in sig) for p in chosen]


def _same_line(line, x, y) -> bool:
    lx, ly = (np.asarray(v, dtype=float) for v in line.get_data())
    return lx.shape == x.shape and np.array_equal(lx, x) and np.array_equal(ly, y)


def _response_axes(ax, panels):
    """(figure, axes array, fresh) for a response's panels: ``ax``, the current figure if
    it holds the same panels (python-control's rule), else a new pyplot figure."""
    import matplotlib.pyplot as plt

    if ax is not None:
        axes = np.asarray(ax, dtype=object)
        axes = axes.reshape(-1, 1) if axes.ndim < 2 else axes  # a sequence: a column
        if axes.size < len(panels):
            raise ValueError(f"ax: {len(panels)} panels need as many axes, got {axes.size}")
        return axes.flat[0].figure, axes, False
    n = len(panels)
    ncols = 2 if n > 3 else 1
    nrows = math.ceil(n / ncols)
    fig = plt.gcf() if plt.get_fignums() else None
    if fig is not None and getattr(fig, "_loop_panels", None) == panels:
        return fig, fig._loop_axes, False
    if fig is None or fig.axes:
        fig = plt.figure(figsize=(5.2 * ncols, 1.9 * nrows + 1.0), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    for a in axes.flat[n:]:
        a.set_visible(False)
    fig._loop_panels, fig._loop_axes, fig._loop_labels = panels, axes, []
    return fig, axes, True


def plot_loop_response(resp, signals=None, *, ax=None, label: str | None = None, title=None,
                       **kwargs):
    """The panels of a closed-loop response through python-control's ``time_response_plot``
    (:meth:`~supercav_ctrl.LoopResponse.plot` documents the parameters).

    Every line is one ``ct.time_response_plot`` call on a one-signal
    ``TimeResponseData`` (in the panel's unit), so python-control draws it,
    labels it and keeps the legend (the system name is this response's
    ``label``).  Returns a ``control.ControlPlot``.
    """
    import control as ct

    from ..studies.metrics import signals as signals_of

    sig = signals_of(resp)
    panels = response_panels(sig, signals)
    numerics = getattr(resp, "numerics", None) or {}
    label = label or numerics.get("controller") or getattr(resp, "sysname", None) or "response"
    fig, axes, fresh = _response_axes(ax, panels)
    drawn = getattr(fig, "_loop_labels", None)
    k = len(drawn) if drawn is not None else 0
    lines = np.empty(axes.shape, dtype=object)
    for idx in np.ndindex(axes.shape):
        lines[idx] = []
    t = sig["time"]
    for i, panel in enumerate(panels):
        idx = np.unravel_index(i, axes.shape)
        a = axes[idx]
        for j, name in enumerate(panel):
            y = sig[name] * SIGNAL_AXES.get(name, (name, 1.0))[1]
            if j == 0:
                text = _SYMBOLS.get(name, name)
                props = {"color": f"C{k % 10}", "linewidth": 1.3, **kwargs}
            elif name in _REFERENCES:
                if any(line.get_gid() == "reference" and _same_line(line, t, y)
                       for line in a.get_lines()):
                    continue  # the same reference, drawn already (z_cmd of a raw step is z_ref)
                text, style = _FOLLOWED[name]
                props = {"color": "0.45", "linestyle": style, "linewidth": 1.0,
                         "gid": "reference"}
            else:
                text, style = _FOLLOWED.get(name, (name, "--"))
                props = {"color": f"C{k % 10}", "linestyle": style, "linewidth": 1.0,
                         "alpha": 0.75}
            data = ct.TimeResponseData(t, y[None, :], output_labels=[text], sysname=label,
                                       issiso=False)
            legend = {"legend_loc": "best"} if a.get_lines() else {"show_legend": False}
            cplt = ct.time_response_plot(data, ax=np.array([[a]]), overlay_signals=True,
                                         **legend, **props)
            lines[idx] += cplt.lines[0, 0]
        a.set_ylabel(SIGNAL_AXES.get(panel[0], (panel[0], 1.0))[0])
        a.set_xlabel("")
        a.grid(True, alpha=0.3)
        if panel[0] == "z" and not a.yaxis_inverted():
            a.invert_yaxis()  # depth is down
    n = len(panels)
    for col in range(axes.shape[1]):  # the time axis under the last panel of each column
        rows = [r for r in range(axes.shape[0]) if r * axes.shape[1] + col < n]
        if rows:
            bottom = axes[rows[-1], col]
            bottom.set_xlabel("time [s]")
            bottom.xaxis.set_tick_params(labelbottom=True)
    if drawn is not None:
        drawn.append(label)
    scenario = getattr(resp, "scenario", None)
    if title is None and (fresh or drawn is not None):
        names = ", ".join(dict.fromkeys(drawn or [label]))
        title = names + (f" on {scenario.name}" if scenario is not None else "")
    if title:
        fig.suptitle(title, fontsize="medium")
    return ct.ControlPlot(lines, axes, fig)


def _as_runs(responses) -> tuple[dict, dict, list]:
    """``({label: signals}, {label: numerics}, [scenarios])`` of one response or several."""
    from ..studies.metrics import signals as signals_of

    def one(r):
        if isinstance(r, dict):  # a signals dict ("time", "z", ...)
            return signals_of(r), {}, None
        sig = r.signals if hasattr(r, "signals") and isinstance(r.signals, dict) \
            else signals_of(r)
        return signals_of(sig), getattr(r, "numerics", None) or {}, getattr(r, "scenario", None)

    single = not isinstance(responses, dict) or "time" in responses
    items = {None: responses} if single else dict(responses)
    runs, numerics, scenarios = {}, {}, []
    for label, r in items.items():
        sig, num, scen = one(r)
        if label is None:
            label = getattr(r, "label", None) or num.get("controller") or "response"
        runs[label], numerics[label] = sig, num
        scenarios.append(scen)
    return runs, numerics, scenarios


def plot_response(responses, signals=None, *, title: str | None = None, caption=None,
                  window=None, scenario=None, axes=None):
    """A paper-style figure of one response or several, with the numerics in its footer.

    Parameters
    ----------
    responses : response, or dict of label -> response
        What :func:`~supercav_ctrl.simulate` returns (any ``TimeResponseData``
        of a loop), a :class:`~supercav_ctrl.RunResult`, or a signals dict
        (``{"time": ..., "z": ...}``, :func:`~supercav_ctrl.metrics.signals`).
        Runs are told apart by line style; one response is labelled by its
        controller.
    signals : list of str, optional
        One panel per name (default: ``z, theta, w, q, delta_e, delta_c,
        planing_force`` and the payload change or disturbance when a run has
        them).  The depth panel also shows the command; with the responses'
        scenario the payload panel shows its schedule.
    title : str, optional
    caption : str or False, optional
        Footer (default: :func:`numerics_caption` of the runs, one line per
        run if they differ); False: none.
    window : (t0, t1), optional
        Time window [s] to draw.
    scenario : Scenario, optional
        Whose payload schedule the payload panel shows (default: the
        responses' own, when they share one).
    axes : array of matplotlib Axes, optional
        Draw on these (one per panel) instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Created through pyplot (a notebook shows it); angles in degrees.
    """
    runs, numerics, scenarios = _as_runs(responses)
    if signals is None:
        names = [p[0] for p in RESPONSE_PANELS]
        names += [p[0] for p in ENVIRONMENT_PANELS
                  if any(p[0] in sig and np.any(sig[p[0]] != 0) for sig in runs.values())]
        names = [n for n in names if any(n in sig for sig in runs.values())]
    else:
        names = [signals] if isinstance(signals, str) else list(signals)
        for n in names:
            if not any(n in sig for sig in runs.values()):
                from ..model.errors import InputError

                raise InputError(f"signals: {n!r} is not a signal of the responses")
    if window is not None:
        t0, t1 = map(float, window)
        runs = {k: {n: v[(s["time"] >= t0) & (s["time"] <= t1)] for n, v in s.items()}
                for k, s in runs.items()}
    if caption is None:
        texts = {k: numerics_caption(v) for k, v in numerics.items()}
        distinct = set(texts.values()) - {""}
        caption = distinct.pop() if len(distinct) == 1 else \
            "\n".join(f"{k}: {v}" for k, v in texts.items() if v)
    known = [s for s in scenarios if s is not None]
    if scenario is None and known and all(s == known[0] for s in scenarios):
        scenario = known[0]
    return plot_signals(runs, names, axes=axes, title=title, caption=caption or None,
                        scenario=scenario, window=window)


#: The paper's figures: panels and title (Fig. 7 and 8 show the payload schedule when
#: :func:`figure_paper` is given the scenario).
PAPER_FIGURES = {
    3: (["z", "w", "theta", "q"], "Fig. 3 — transient responses, 3 m step"),
    4: (["delta_e", "delta_c"], "Fig. 4 — control actions, 3 m step"),
    5: (["z", "w"], "Fig. 5 — AFOSMC for several fractional orders β"),
    6: (["planing_force", "w"], "Fig. 6 — planing force during the step"),
    7: (["z", "depth_error", "mass_change"], "Fig. 7 — payload changes: (a) depth, (b) payload"),
    8: (["delta_e", "delta_c", "mass_change"],
        "Fig. 8 — control actions under payload changes (and the payload)"),
    9: (["alpha1", "alpha2"], "Fig. 9 — adaptive correction factors (AFOSMC)"),
    10: (["z", "depth_error", "dist_force"],
         "Fig. 10 — depth under an external disturbance from t = 3 s"),
    11: (["delta_e", "delta_c"], "Fig. 11 — control actions under the disturbance"),
}


def figure_paper(number: int, runs: dict, numerics: dict, path, *, window=None,
                 scenario=None):
    """Write the figure that corresponds to the paper's Fig. ``number`` to ``path``.

    ``runs``: label -> signals; ``scenario``: the runs' scenario (its payload
    schedule is drawn on the payload panel of Fig. 7 and 8).  Returns ``path``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names, title = PAPER_FIGURES[number]
    runs = {k: dict(s, depth_error=s["z"] - s["z_cmd"]) if "z_cmd" in s else s
            for k, s in runs.items()}
    fig = plot_response(runs, names, title=title, caption=numerics_caption(numerics) or False,
                        window=window, scenario=scenario)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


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
    data = {}
    for label, res in results.items():
        v = np.array([r[metric] for r in res.rows if r["status"] == "ok"], float)
        data[label] = (v, len(res.rows) - v.size)
    finite = np.concatenate([v[np.isfinite(v)] for v, _ in data.values()] or [np.zeros(0)])
    edges = np.histogram_bin_edges(finite, bins=bins) if finite.size else bins
    for k, (label, (v, unfinished)) in enumerate(data.items()):
        req = _requirement_of(results[label], metric)
        text = label
        if req is not None and req["probability"] is not None:
            lo, hi = req["interval"]
            text += (f": P({req['test']} {req['threshold']:g}) = {req['probability']:.2f} "
                     f"[{lo:.2f}, {hi:.2f}]")
        extra = [f"{unfinished} not finished"] if unfinished else []
        if np.isinf(v).any():
            extra.append(f"{int(np.isinf(v).sum())} infinite")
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
    from ..studies.metrics import METRIC_UNITS

    ax.set_xlabel(f"{metric} [{METRIC_UNITS.get(metric, '-')}]")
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
    for cell, color, label in (("pass", "C2", "pass"), ("fail", "C3", "fail"),
                               ("n/a", "C0", None)):
        m = finite & (col == cell)
        if m.any():
            ax.plot(x[m], y[m], ".", ms=3, color=color, label=label if req else None)
    top = np.nanmax(y[finite]) if finite.any() else 1.0
    if (~ok).any() or (ok & np.isinf(y)).any():
        m = ~ok | (ok & np.isinf(y))
        ax.plot(x[m], np.full(m.sum(), top), "x", color="red", ms=5,
                label="not finished / infinite")
    if req is not None:
        ax.axhline(req["threshold"], color="k", ls="--", lw=0.8)
    w = result.worst
    if w is not None and w["metric"] == metric and math.isfinite(w[metric]):
        ax.plot([w[name]], [w[metric]], "*", color="k", ms=10, label="worst case")
    ax.set_xlabel(name)
    ax.set_ylabel(metric)
    ax.grid(True, alpha=0.3)
    return ax


def robust_figures(result, out) -> list:
    """``distributions.png`` (each metric's histogram with its requirement) and
    ``scatter.png`` (each metric against each uncertain name) of a robustness study.
    Returns the files written."""
    from pathlib import Path

    from matplotlib.figure import Figure

    out = Path(out)
    metrics = robust_metrics(result)
    if not result.rows:
        return []
    paths = []
    ncol = min(3, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig = Figure(figsize=(5.2 * ncol, 3.4 * nrow), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False).ravel())
    for ax, m in zip(axes, metrics, strict=False):
        plot_robust_distribution(result, m, ax=ax)
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    fig.suptitle(f"{result.controller} on {result.scenario.name}: {len(result.rows)} samples "
                 f"over " + ", ".join(result.names))
    paths.append(out / "distributions.png")
    fig.savefig(paths[-1], dpi=100)
    names = result.names
    fig = Figure(figsize=(3.3 * len(names) + 0.5, 2.4 * len(metrics) + 0.5),
                 layout="constrained")
    grid = fig.subplots(len(metrics), len(names), squeeze=False)
    for i, m in enumerate(metrics):
        for j, n in enumerate(names):
            plot_robust_scatter(result, m, n, ax=grid[i, j])
            if j:
                grid[i, j].set_ylabel("")
            if i < len(metrics) - 1:
                grid[i, j].set_xlabel("")
    handles, labels = grid[0, 0].get_legend_handles_labels()
    if handles:
        grid[0, 0].legend(fontsize=6)
    fig.suptitle(f"{result.controller} on {result.scenario.name} (dashed: requirement)",
                 fontsize="medium")
    paths.append(out / "scatter.png")
    fig.savefig(paths[-1], dpi=90)
    return paths


# ----------------------------------------------------------------------------- authority
def authority_figure(rows, path, *, verified=None, reach=None):
    """IAE, ISE, settling time and overshoot of each controller against the deflection
    limit (rows of :func:`~supercav_ctrl.studies.experiments.authority_table`), with the
    paper's Table 1 IAE and ISE as dashed lines; ``verified`` ``{(controller, delta_max):
    metrics}`` from python-control as open circles.  Returns the path."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 7), layout="constrained")
    panels = fig.subplots(2, 2, sharex=True).ravel()
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    spec = (("iae", "IAE [m s]"), ("ise", "ISE [m$^2$ s]"),
            ("settling_time", "settling time (2 %) [s]"), ("overshoot", "overshoot [%]"))
    for ax, (m, label) in zip(panels, spec, strict=True):
        for k, c in enumerate(controllers):
            sel = sorted((r for r in rows if r["controller"] == c), key=lambda r: r["delta_max"])
            x = np.array([r["delta_max"] for r in sel])
            y = np.array([r[m] if r["status"] == "ok" else math.nan for r in sel], float)
            ax.plot(x, y, "o-", ms=3, color=f"C{k}", label=c)
            bad = np.array([r["status"] != "ok" for r in sel])
            if bad.any():  # on the bottom edge: no value to draw
                ax.plot(x[bad], np.full(bad.sum(), 0.03), "x", color=f"C{k}", ms=7,
                        transform=ax.get_xaxis_transform(),
                        label=f"{c}: did not finish")
            paper = sel[0].get(f"paper_{m}", math.nan) if sel else math.nan
            if isinstance(paper, float) and math.isfinite(paper):
                ax.axhline(paper, color=f"C{k}", ls="--", lw=0.9, label=f"{c}: paper Table 1")
            for (vc, vd), vm in (verified or {}).items():
                if vc == c and math.isfinite(vm.get(m, math.nan)):
                    ax.plot([vd], [vm[m]], "o", mfc="none", mec="k", ms=8)
        ax.axvspan(0.5, max(r["delta_max"] for r in rows), color="0.95", zorder=0)
        ax.set_ylabel(label)
        ax.set_xscale("log")
        ticks = [t for t in (0.35, 0.5, 1.0, 2.0, 3.0, 5.0) if t <= max(r["delta_max"]
                                                                     for r in rows)]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.minorticks_off()
        ax.grid(True, alpha=0.3)
    fig.supxlabel("deflection limit of both surfaces ±δmax [rad], log scale (shaded: beyond "
                  "0.5 rad, where linear lift is not credible)", fontsize=9)
    panels[0].legend(fontsize=7)
    if any(verified or {}):
        panels[1].plot([], [], "o", mfc="none", mec="k", label="python-control")
        panels[1].legend(fontsize=7)
    fig.suptitle("Actuator authority: raw 3 m step, planing on, the paper's gains")
    fig.savefig(path, dpi=110)
    return path


# ----------------------------------------------------------------------------- fractional
def _fit_ylim(ax, lo, hi):
    peak = 0.0
    for line in ax.get_lines():
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        inside = (x >= lo) & (x <= hi)
        if inside.any():
            peak = max(peak, float(np.max(np.abs(y[inside]))))
    if peak > 0:
        ax.set_ylim(-1.25 * peak, 1.25 * peak)


def plot_bode_vs_ideal(
    sys,
    alpha: float,
    omega=None,
    *,
    axes=None,
    label: str | None = None,
    band: tuple[float, float] | None = None,
    ideal: bool = True,
    **line_kwargs,
):
    """Bode diagram of a filter against the ideal (j omega)^alpha, with the errors.

    Also importable as ``supercav_ctrl.fractional.plot_bode_vs_ideal``.

    Parameters
    ----------
    sys : control.LTI or (zeros, poles, gain)
        SISO filter (for example from :func:`~supercav_ctrl.oustaloup`) or its zpk triple.
    alpha : float
        Order of the ideal operator.
    omega : array_like, optional
        Frequencies [rad/s]; default: two decades beyond the filter's band
        (``sys.oustaloup_settings``) or beyond ``band``, else 1e-4..1e4.
    axes : sequence of 4 matplotlib Axes, optional
        Magnitude [dB], phase [deg], magnitude error [dB] and phase error [deg]
        panels; if omitted, a new figure through pyplot (a notebook shows it;
        ``lines[0].figure`` is it).
    label : str, optional
        Legend label of the filter's lines.
    band : (wb, wh), optional
        Band edges to mark with dotted vertical lines (default: the filter's;
        ``()`` marks none).  When given, the error panels are zoomed on the
        inner band [10 wb, wh/10] (taking every line already on them into account).
    ideal : bool
        Also draw the ideal response (black dashed) on the first two panels.
    **line_kwargs
        Passed to ``Axes.semilogx`` for the filter's lines.

    Returns
    -------
    list of matplotlib.lines.Line2D
        The filter's four lines (magnitude, phase, magnitude error, phase error).
    """
    from ..fractional import ideal_comparison

    c = ideal_comparison(sys, alpha, omega, band=band)
    omega, G, band = c["omega"], c["response"], c["band"]
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(4, 1, sharex=True, figsize=(7, 9), layout="constrained")
    ax_m, ax_p, ax_em, ax_ep = axes
    lines = [
        ax_m.semilogx(omega, 20 * np.log10(np.abs(G)), label=label, **line_kwargs)[0],
        ax_p.semilogx(omega, np.degrees(np.angle(G)), label=label, **line_kwargs)[0],
        ax_em.semilogx(omega, c["magnitude_error"], label=label, **line_kwargs)[0],
        ax_ep.semilogx(omega, c["phase_error"], label=label, **line_kwargs)[0],
    ]
    if ideal:
        ideal_label = f"ideal (j\u03c9)^{alpha:g}"
        ax_m.semilogx(omega, 20 * alpha * np.log10(omega), "k--", lw=1, label=ideal_label)
        ax_p.semilogx(omega, np.full_like(omega, 90.0 * alpha), "k--", lw=1, label=ideal_label)
    if band:
        for ax in axes:
            for edge in band:
                ax.axvline(edge, color="0.6", ls=":", lw=1)
        lo, hi = 10.0 * band[0], band[1] / 10.0
        if lo < hi:  # zoom the error panels on the inner band (all lines drawn so far)
            for ax in (ax_em, ax_ep):
                _fit_ylim(ax, lo, hi)
    ax_m.set_ylabel("magnitude [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_em.set_ylabel("magnitude error [dB]")
    ax_ep.set_ylabel("phase error [deg]")
    ax_ep.set_xlabel("frequency \u03c9 [rad/s]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    return lines


# ----------------------------------------------------------------------------- bifurcation
def plot_bifurcation(result, axes=None, *, label: str | None = None, paper_band=(25.0, 27.0)):
    """Fig. 2 style: w extrema against mass, with eigenvalues, Floquet moduli and counts.

    ``result``: a :class:`~supercav_ctrl.BifurcationResult`; ``axes``: two or three
    matplotlib axes (created, three, through pyplot if None: a notebook shows them).

    1. w after the transient: equilibria (black dots), extrema of periodic
       (red dots) and other (blue) motions, and the extrema of the periodic
       orbit on the basin edge (red circles: open if unstable, filled if
       stable); diverged runs marked by a grey x along the top; the planing
       onset dotted.
    2. max Re(eigenvalue) at the equilibrium (black) and the largest
       nontrivial |Floquet multiplier| of the orbits found (red, log scale).
    3. Outcome of the initial conditions per mass (bars) and the critical
       initial heave velocity ``edge_w0`` (line, right axis).

    The paper's recommended range (25-27 kg) is shaded and the nominal mass
    dashed.  Returns the artists (their ``figure`` is the figure).
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(3, 1, sharex=True, height_ratios=[3, 2, 1.4], figsize=(7, 8),
                               layout="constrained")
    ax1, ax2 = axes[0], axes[1]
    arts = []
    styles = {"equilibrium": dict(color="k", marker=".", s=6),
              "periodic": dict(color="C3", marker=".", s=8),
              "other": dict(color="C0", marker=".", s=3)}
    for kind, st in styles.items():
        pts = [(e["mass_kg"], e["w"]) for e in result.extrema if e["classification"] == kind]
        if pts:
            m, w = np.array(pts).T
            arts.append(ax1.scatter(m, w, label=kind, **st))
    found = [o for o in result.orbits if o["orbit_found"]]
    for stable in (False, True):
        pts = [(o["mass_kg"], float(v)) for o in found if bool(o["stable"]) == stable
               for v in o["w_extrema"].split(";")]
        if pts:
            m, w = np.array(pts).T
            arts.append(ax1.scatter(m, w, s=14, marker="o", edgecolors="C3",
                                    facecolors="C3" if stable else "none",
                                    label=("stable" if stable else "unstable")
                                    + " periodic orbit (edge)"))
    div = sorted({r["mass_kg"] for r in result.runs if r["classification"] == "diverged"})
    if div:
        arts.append(ax1.scatter(div, [0.97] * len(div), marker="x", color="0.5",
                                transform=ax1.get_xaxis_transform(), clip_on=False,
                                label="diverged (some ICs)"))
    onset = result.equilibria[0]["planing_onset"] if result.equilibria else math.nan
    w_all = [abs(e["w"]) for e in result.extrema] + [
        abs(float(v)) for o in found for v in o["w_extrema"].split(";")]
    if w_all and max(w_all) > 0.5 * onset:
        for sgn in (1, -1):
            ax1.axhline(sgn * onset, color="C1", lw=0.8, ls=":")
        ax1.text(0.99, -onset, "planing onset |w_c| ", color="C1", fontsize="x-small",
                 ha="right", va="top", transform=ax1.get_yaxis_transform())
    lo, hi = float(result.masses.min()), float(result.masses.max())
    pad = 0.03 * (hi - lo) if hi > lo else 0.5
    for ax in axes:
        if paper_band and paper_band[1] >= lo and paper_band[0] <= hi:
            ax.axvspan(*paper_band, color="C2", alpha=0.12, lw=0)
        if lo <= result.nominal_mass <= hi:
            ax.axvline(result.nominal_mass, color="0.6", lw=0.8, ls="--")
        ax.set_xlim(lo - pad, hi + pad)
    ax1.set_ylabel("w after the transient [m/s]")
    ax1.set_title(label or f"gain set {result.gain_set!r}", fontsize="small")
    ax1.legend(fontsize="x-small", loc="best")
    m = [e["mass_kg"] for e in result.equilibria]
    re = [e["max_real_eig"] for e in result.equilibria]
    arts += ax2.plot(m, re, "k.-", lw=1, label="max Re(eig) at equilibrium")
    ax2.axhline(0.0, color="0.3", lw=0.6)
    finite = [v for v in re if math.isfinite(v)]
    if finite and max(finite) > 0 and max(finite) - min(finite) > 50:
        ax2.set_yscale("symlog", linthresh=1.0)
    ax2.set_ylabel("max Re(eigenvalue) [1/s]")
    ax2.set_xlabel("total vehicle mass [kg]")
    fl = [(o["mass_kg"], o["floquet_max_nontrivial"]) for o in found] + [
        (r["mass_kg"], r["floquet_max_nontrivial"]) for r in result.runs
        if r["orbit_converged"]]
    if fl:
        tw = ax2.twinx()
        mm, mu = np.array(fl).T
        arts += tw.plot(mm, mu, "o", color="C3", ms=3, mfc="none",
                        label="max nontrivial |Floquet multiplier|")
        tw.axhline(1.0, color="C3", lw=0.6, ls=":")
        tw.set_yscale("log")
        tw.set_ylabel("|Floquet multiplier| (orbits)", color="C3")
        tw.legend(fontsize="x-small", loc="lower right")
    ax2.legend(fontsize="x-small", loc="upper left")
    if len(axes) > 2:
        ax3 = axes[2]
        rows = result.summary()
        m = np.array([r["mass_kg"] for r in rows])
        width = 0.8 * (np.min(np.diff(m)) if m.size > 1 else 1.0)
        bottom = np.zeros(m.size)
        colors = {"equilibrium": "k", "periodic": "C3", "other": "C0", "diverged": "0.6"}
        for kind, color in colors.items():
            n = np.array([r[f"n_{kind}"] for r in rows], dtype=float)
            if n.any():
                arts.append(ax3.bar(m, n, width, bottom=bottom, color=color, label=kind))
            bottom += n
        ax3.set_ylabel("initial conditions")
        ax3.set_xlabel("total vehicle mass [kg]")
        ax3.legend(fontsize="x-small", loc="lower left")
        edge = [(o["mass_kg"], o["edge_w0"]) for o in result.orbits
                if math.isfinite(o["edge_w0"])]
        if edge:
            tw3 = ax3.twinx()
            em, ew = np.array(edge).T
            arts += tw3.plot(em, ew, "-", color="C1", lw=1.2)
            tw3.set_ylabel("edge w0 [m/s]", color="C1")
        ax2.set_xlabel("")
    return arts
