"""Response plots of the toolbox and the helpers every figure shares, drawn from data
(matplotlib imported only when called).

* responses: :func:`plot_loop_response` (what ``resp.plot()`` draws),
  :func:`plot_response` (a paper-style figure of any response or responses, with the
  numerics caption) and :func:`plot_signals` (the same of signal dicts), all drawn by
  one routine whose every line is a python-control ``time_response_plot``;
  :func:`figure_paper` (the paper's figures) and :func:`tune_figure` (a tuning's start
  and optimum), written to files (:func:`save_figure`);
* shared helpers: :func:`response_panels`, :func:`payload_schedule`, the captions
  :func:`numerics_caption` and :func:`oustaloup_caption`, and a signal's axis label
  and unit (:func:`signal_axis`, from the loop's table of signals,
  :data:`~supercav_ctrl.loop.signals.SIGNALS`).

The figures of studies drawn from their result data (sweeps, robustness, actuator
authority) live in :mod:`.study_figures`, the analysis plots (an Oustaloup
filter against (j omega)^alpha, the bifurcation diagram) in :mod:`.analysis_plots`;
their public names are importable from here too, so that ``sc.plotting`` holds every
figure of the toolbox.

Functions that draw on given axes return their artists (or axes); given none,
they create their figure through pyplot, so that a notebook shows it, and
return it (or artists whose ``figure`` it is).  They never call ``show()``.
The file writers close the figures they draw (or draw on a
``matplotlib.figure.Figure`` that pyplot does not keep).  Angles are shown in
degrees, the unit people think in.
"""

from __future__ import annotations

import math

import numpy as np

from ..loop.signals import SIGNALS
from ..model.errors import InputError
from . import analysis_plots, study_figures
from .analysis_plots import *  # noqa: F403 -- sc.plotting holds every figure of the toolbox
from .study_figures import *  # noqa: F403

__all__ = ["signal_axis", "DERIVED", "RESPONSE_PANELS", "ENVIRONMENT_PANELS", "PAPER_FIGURES",
           "response_panels", "plot_loop_response", "plot_response", "plot_signals",
           "payload_schedule", "numerics_caption", "oustaloup_caption", "figure_paper",
           "save_figure", "tune_figure", *analysis_plots.__all__, *study_figures.__all__]

#: What the paper's figures derive from the signals, beside the signals themselves
#: (:data:`~supercav_ctrl.loop.signals.SIGNALS`): axis label and scale from SI.
DERIVED = {"depth_error": ("depth error z - z_cmd [mm]", 1000.0)}


def signal_axis(name: str) -> tuple[str, float]:
    """A signal's axis label (its words and the unit shown) and the factor from its SI
    value to the value drawn (degrees for angles); its name and 1 for a signal the table
    does not know (an output of a user's controller)."""
    if name in DERIVED:
        return DERIVED[name]
    s = SIGNALS.get(name)
    return (s.axis, s.scale) if s is not None else (name, 1.0)


def _symbol(name: str) -> str:
    """A signal's name in a legend (``θ`` for ``theta``): its symbol, else its name."""
    return getattr(SIGNALS.get(name), "symbol", "") or name


#: Panels of a closed-loop response (:meth:`~supercav_ctrl.LoopResponse.plot`,
#: :func:`plot_response`): the loop's signal first, then what it follows (grey).
RESPONSE_PANELS = (("z", "z_ref", "z_cmd"), ("theta", "theta_ref"), ("w",), ("q",),
                   ("delta_e", "delta_e_cmd"), ("delta_c", "delta_c_cmd"), ("planing_force",))

#: Panels added when the scenario has them (the signal is not zero throughout).
ENVIRONMENT_PANELS = (("mass_change",), ("dist_force",), ("dist_moment",))

#: What a panel's signal follows, in the legend ("reference z_ref") and its line style: the
#: scenario's references (grey, drawn once for responses that share them) and the
#: controller's commands (dashed, in the colour of their response).
_FOLLOWED = {"z_ref": ("reference", "--"), "z_cmd": ("command", ":"),
             "theta_ref": ("reference", "--"), "delta_e_cmd": ("command", "--"),
             "delta_c_cmd": ("command", "--")}
#: References and commands drawn over the signal they are for (the explorer draws them alike).
PLOTTED_REFERENCES = ("z_ref", "z_cmd", "theta_ref")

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
    lim = numerics.get("actuator_delta_max")
    if lim:
        parts.append(f"limits ±{lim[0]:g}/±{lim[1]:g} rad, {numerics.get('allocation')}")
    return "; ".join(parts)


def payload_schedule(scenario, window=None) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's payload schedule as the corners of a ``steps-post`` line: times [s]
    (0, each change, the end) and the payload change from each on [kg]; within
    ``window`` (t0, t1) if given."""
    t0, t1 = (0.0, scenario.duration) if window is None else map(float, window)
    before = [float(dm) for tk, dm in scenario.mass_schedule if tk <= t0]
    inside = [(float(tk), float(dm)) for tk, dm in scenario.mass_schedule if t0 < tk < t1]
    values = [before[-1] if before else 0.0, *(dm for _, dm in inside)]
    return np.array([t0, *(tk for tk, _ in inside), t1]), np.array([*values, values[-1]])


def _given_axes(ax, n: int, name: str):
    """(figure, axes): ``ax`` (given as the parameter ``name``) as a 2-D array of at least
    ``n`` axes (a sequence: a column), and their figure."""
    axes = np.asarray(ax, dtype=object)
    axes = axes.reshape(-1, 1) if axes.ndim < 2 else axes
    if axes.size < n:
        raise ValueError(f"{name}: {n} panels need as many axes, got {axes.size}")
    return axes.flat[0].figure, axes


def _same_line(line, x, y) -> bool:
    lx, ly = (np.asarray(v, dtype=float) for v in line.get_data())
    return lx.shape == x.shape and np.array_equal(lx, x) and np.array_equal(ly, y)


def _draw(axes, panels, sig, label: str, k: int, *, paper: bool = False, **kwargs):
    """Draw one response's signals ``sig`` on the panels, the ``k``-th response drawn on
    them; the lines, an array of lists shaped as ``axes``.

    Every line is one ``ct.time_response_plot`` call on a one-signal
    ``TimeResponseData`` (in the panel's unit, the system name ``label``).  A panel's
    first signal is drawn in the response's colour (and, ``paper``, its line style), the
    references it follows grey (once for responses that share them), its commands
    dashed in its colour.  python-control labels the lines and keeps each panel's
    legend; ``paper``: the lines are labelled by the response's ``label`` and the
    reference's word (``command``), for the caller's legend.  Signals ``sig`` lacks
    are left out, a panel whose first signal it lacks (or an empty one) stays empty.
    """
    import control as ct

    t = sig["time"]
    lines = np.empty(axes.shape, dtype=object)
    for i, idx in enumerate(np.ndindex(axes.shape)):
        lines[idx] = []
        panel = panels[i] if i < len(panels) else ()
        if not panel or panel[0] not in sig:
            continue
        a = axes[idx]
        for j, name in enumerate(n for n in panel if n in sig):
            y = sig[name] * signal_axis(name)[1]
            word, style = _FOLLOWED.get(name, ("", "--"))
            if j == 0:
                props = {"color": f"C{k % 10}", "linewidth": 1.3,
                         "linestyle": _STYLES[k % len(_STYLES)] if paper else "-", **kwargs}
            elif name in PLOTTED_REFERENCES:
                if any(line.get_gid() == "reference" and _same_line(line, t, y)
                       for line in a.get_lines()):
                    continue  # the same reference, drawn already (z_cmd of a raw step is z_ref)
                props = {"color": "0.45", "linestyle": style, "linewidth": 1.0,
                         "gid": "reference"}
            else:
                props = {"color": f"C{k % 10}", "linestyle": style, "linewidth": 1.0,
                         "alpha": 0.75}
            if paper:
                props.update(label=label if j == 0 else word, show_legend=False)
            else:
                props.update({"legend_loc": "best"} if a.get_lines() else {"show_legend": False})
            data = ct.TimeResponseData(t, y[None, :], issiso=False, sysname=label,
                                       output_labels=[f"{word} {_symbol(name)}".strip()])
            cplt = ct.time_response_plot(data, ax=np.array([[a]]), overlay_signals=True, **props)
            lines[idx] += cplt.lines[0, 0]
    return lines


def _label_panels(axes, panels) -> None:
    """Each panel's y label (its first signal's), grid and depth downwards, the spare axes
    hidden, and the time axis under the last panel of each column."""
    n = len(panels)
    for a, panel in zip(axes.flat, panels, strict=False):
        a.set_ylabel(signal_axis(panel[0])[0])
        a.set_xlabel("")
        a.grid(True, alpha=0.3)
        if panel[0] == "z" and not a.yaxis_inverted():
            a.invert_yaxis()  # depth is down
    for a in axes.flat[n:]:
        a.set_visible(False)
    for a in axes.flat[max(n - axes.shape[1], 0):n]:  # the last panel of each column
        a.set_xlabel("time [s]")
        a.xaxis.set_tick_params(labelbottom=True)  # over a hidden panel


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
    panels = [("z", "z_cmd") if name == "z" and reference else (name,) for name in names]
    schedule = scenario is not None and bool(scenario.mass_schedule)
    if axes is None:
        ncols = 2 if len(names) > 2 else 1
        fig = plt.figure(figsize=(5.2 * ncols, 2.6 * math.ceil(len(names) / ncols) + 0.6))
        axes = fig.subplots(math.ceil(len(names) / ncols), ncols, sharex=True, squeeze=False)
    else:
        fig, axes = _given_axes(axes, len(names), "axes")
    drawn = [() if schedule and p[0] == "mass_change" else p for p in panels]
    for k, (label, sig) in enumerate(runs.items()):
        _draw(axes, drawn, sig, label, k, paper=True)
    _label_panels(axes, panels)
    for ax, name in zip(axes.flat, names, strict=False):
        if name == "mass_change" and schedule:
            ts, dm = payload_schedule(scenario, window)
            ax.plot(ts, dm, drawstyle="steps-post", color="k", lw=1.2,
                    label="payload schedule", gid="payload_schedule")
            ax.legend(fontsize=8, loc="best")
        if name == "depth_error":  # zoom on the held depth, after the dive
            tail = [sig[name][sig["time"] >= 3.0] * signal_axis(name)[1] for sig in runs.values()
                    if name in sig and np.any(sig["time"] >= 3.0)]
            if tail:
                span = max(float(np.max(np.abs(v))) for v in tail) * 1.3 or 1.0
                ax.set_ylim(-span, span)
                ax.set_title("after t = 3 s (zoom)", fontsize=8)
    first = axes.flat[0]  # the runs' legend, the reference last
    first.legend(handles=sorted(first.get_lines(), key=lambda line: line.get_gid() == "reference"),
                 fontsize=8, loc="best")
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
    and its command), a tuple of names is one panel.  A name the response lacks (or an
    empty panel) is an InputError naming it.
    """
    by_first = {p[0]: p for p in (*RESPONSE_PANELS, *ENVIRONMENT_PANELS)}
    if signals is None:
        chosen = [p for p in RESPONSE_PANELS if p[0] in sig]
        chosen += [p for p in ENVIRONMENT_PANELS if p[0] in sig and np.any(sig[p[0]] != 0)]
    else:
        chosen = []
        for item in [signals] if isinstance(signals, str) else signals:
            named = (item,) if isinstance(item, str) else tuple(item)
            bad = next((repr(n) for n in named if n not in sig), None if named else "()")
            if bad is not None:
                raise InputError(f"signals: {bad} is not a signal of the response; signals: "
                                 f"{', '.join(k for k in sig if k != 'time')}")
            chosen.append(by_first.get(item, named) if isinstance(item, str) else named)
    return [tuple(n for n in p if n in sig) for p in chosen]


def _response_axes(ax, panels):
    """(figure, axes array) for a response's panels: ``ax``, the current figure if it holds
    the same panels (python-control's rule), else a new pyplot figure (which records the
    labels of the responses drawn on it, ``_loop_labels``, for its title)."""
    import matplotlib.pyplot as plt

    if ax is not None:
        return _given_axes(ax, len(panels), "ax")
    fig = plt.gcf() if plt.get_fignums() else None
    if fig is not None and getattr(fig, "_loop_panels", None) == panels:
        return fig, fig._loop_axes
    ncols = 2 if len(panels) > 3 else 1
    nrows = math.ceil(len(panels) / ncols)
    if fig is None or fig.axes:
        fig = plt.figure(figsize=(5.2 * ncols, 1.9 * nrows + 1.0), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    fig._loop_panels, fig._loop_axes, fig._loop_labels = panels, axes, []
    return fig, axes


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

    runs, _, (scenario,) = _as_runs(resp)
    own, sig = next(iter(runs.items()))
    label = label or own
    panels = response_panels(sig, signals)
    fig, axes = _response_axes(ax, panels)
    drawn = getattr(fig, "_loop_labels", None)  # a figure of responses: their labels
    lines = _draw(axes, panels, sig, label, len(drawn) if drawn is not None else 0, **kwargs)
    _label_panels(axes, panels)
    if drawn is not None:
        drawn.append(label)
        if title is None:
            title = ", ".join(dict.fromkeys(drawn)) + (f" on {scenario.name}"
                                                       if scenario is not None else "")
    if title:
        fig.suptitle(title, fontsize="medium")
    return ct.ControlPlot(lines, axes, fig)


def _as_runs(responses) -> tuple[dict, dict, list]:
    """``({label: signals}, {label: numerics}, [scenarios])`` of one response or several."""
    from ..runs.metrics import signals as signals_of

    single = not isinstance(responses, dict) or "time" in responses
    runs, numerics, scenarios = {}, {}, []
    for label, r in ({None: responses} if single else responses).items():
        num = getattr(r, "numerics", None) or {}  # a signals dict ("time", "z", ...): none
        if label is None:
            label = getattr(r, "label", None) or num.get("controller") \
                or getattr(r, "sysname", None) or "response"
        sig = r.signals if isinstance(getattr(r, "signals", None), dict) else r
        runs[label], numerics[label] = signals_of(sig), num
        scenarios.append(getattr(r, "scenario", None))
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
        chosen = {p[0] for sig in runs.values() for p in response_panels(sig)}
        names = [p[0] for p in (*RESPONSE_PANELS, *ENVIRONMENT_PANELS) if p[0] in chosen]
    else:
        names = [signals] if isinstance(signals, str) else list(signals)
        for n in names:
            if not any(n in sig for sig in runs.values()):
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


def save_figure(fig, path, dpi: int):
    """Write ``fig`` to ``path`` and close it (pyplot keeps it no longer); ``path``."""
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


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
    names, title = PAPER_FIGURES[number]
    runs = {k: dict(s, depth_error=s["z"] - s["z_cmd"]) if "z_cmd" in s else s
            for k, s in runs.items()}
    fig = plot_response(runs, names, title=title, caption=numerics_caption(numerics) or False,
                        window=window, scenario=scenario)
    return save_figure(fig, path, dpi=120)


def tune_figure(result, path):
    """The start and the tuned design of a :class:`~supercav_ctrl.TuneResult` on its tuning
    scenario (``result.traces``): depth and deflections, as :func:`plot_response` draws
    them, written to ``path``.  Returns the path, or None if no run finished."""
    traces = {k: v for k, v in (result.traces or {}).items() if v and "z" in v}
    if not traces:
        return None
    tuned = ", ".join(f"{k} = {v:.4g}" for k, v in result.best.items())
    fig = plot_response(traces, ["z", "delta_e", "delta_c"], caption=False,
                        scenario=result.scenario,
                        title=f"{result.controller} tuned for {result.objective} on "
                              f"{result.scenario.name}: {tuned}")
    return save_figure(fig, path, dpi=110)
