"""``explore``: a live design session in Jupyter on the compiled engine.

Sliders for the names of a :class:`~supercav_ctrl.DesignSpace` (the controller's gains and
settings by default, any study name on request), a scenario choice, the response figure,
the metrics with the paper's five requirements, a pin for comparison, and the current
values as Python and as command-line flags.  Every change runs the loop on the casadi
engine: the loop is compiled once (a rebuilt controller of the same structure reuses the
compiled simulator) and the values are its run-time parameters.
"""

from __future__ import annotations

import html
import math
import threading
import time

from ..loop.scenarios import SCENARIOS, Scenario
from ..model.domain import SimulationError
from ..model.errors import InputError
from ..report.plotting import numerics_caption
from ..runs.metrics import METRIC_KEYS, METRIC_UNITS
from ..runs.simulation import measure, simulate
from ..studies.design import INTEGER_AXES, DesignSpace
from ..studies.experiments import REQUIREMENTS, requirement_met
from ..studies.tune import default_bounds
from .figure import ResponseFigure
from .latest import LatestWins
from .snippets import command_line, python_code

__all__ = ["explore", "Explorer", "require_ipywidgets"]

INSTALL = 'python3 -m pip install "supercav_ctrl[interactive]"'


def require_ipywidgets():
    """The ``ipywidgets`` module, or an ``ImportError`` saying how to install it."""
    try:
        import ipywidgets
    except ImportError:
        raise ImportError(f"sc.explore needs ipywidgets (the 'interactive' extra): {INSTALL}"
                          ) from None
    return ipywidgets


def _slider(w, space, name: str, bounds):
    """A slider over ``bounds`` (default: the tuner's box) around the base value."""
    v = space.value(name)
    lo, hi = bounds if bounds is not None else default_bounds(space, name)
    lo, hi = min(float(lo), v), max(float(hi), v)
    common = {"description": name, "continuous_update": True, "layout": {"width": "20em"},
              "style": {"description_width": "6.5em"},
              "_dom_classes": ["sc-slider-" + name.replace(".", "-")]}  # for the page's tests
    if name in INTEGER_AXES:
        return w.IntSlider(value=round(v), min=max(1, math.floor(lo)), max=math.ceil(hi),
                           **common)
    if lo > 0 and hi / lo >= 100:
        return w.FloatLogSlider(value=v, min=math.log10(lo), max=math.log10(hi), step=0.01,
                                readout_format=".3", **common)
    step = 10.0 ** math.floor(math.log10((hi - lo) / 100)) if hi > lo else 0.01
    lo = math.floor(lo / step) * step  # the value on the slider's grid (the page snaps to it)
    return w.FloatSlider(value=v, min=lo, max=hi, step=step, readout_format=".4", **common)


def _table(rows) -> str:
    cells = "".join("<tr>" + "".join(f"<td style='padding:0 .5em'>{c}</td>" for c in r)
                    + "</tr>" for r in rows)
    return f"<table style='font-size:90%;white-space:nowrap'>{cells}</table>"


class Explorer:
    """The live explorer :func:`explore` returns (see there for the parameters).

    Attributes
    ----------
    widget : ipywidgets.VBox
        The whole interface (the explorer displays itself in a notebook).
    sliders : dict
        Name -> its ipywidgets slider.
    scenario : ipywidgets.Dropdown
        The scenario choice.
    figure : matplotlib.figure.Figure
        The response figure, redrawn after each run (shown as PNG in ``widget``).
    response : LoopResponse or None
        The current run (partial for a diverged one; None if it failed).
    metrics : dict
        Every criterion of the current run (NaN where it did not finish).
    timing : dict
        Seconds the last run took to ``simulate`` (with its undisturbed twin) and ``draw``.
    """

    def __init__(self, controller, scenario, params, settings, threaded, numerics):
        w = require_ipywidgets()
        self._controller, self._settings, self._numerics = controller, settings, numerics
        label = f"{scenario.name} (given)" if isinstance(scenario, Scenario) else scenario
        self._scenarios, self._spaces = {label: scenario, **{n: n for n in SCENARIOS}}, {}
        space = self._space(label)
        if params is None:
            params = [n for n in space.axis_names() if space.kind(n) in ("param", "setting")]
        params = dict(params) if isinstance(params, dict) else dict.fromkeys(params)
        self.sliders = {n: _slider(w, space, n, b) for n, b in params.items()}
        self._base = {n: s.value for n, s in self.sliders.items()}
        self.scenario = w.Dropdown(options=list(self._scenarios), value=label,
                                   description="scenario")
        pin, unpin = w.Button(description="pin"), w.Button(description="clear pins")
        pin.on_click(lambda _: self.pin())
        unpin.on_click(lambda _: self.unpin())
        self._drawing = ResponseFigure(space.loop.output_labels)
        self.figure = self._drawing.figure
        self._image = w.Image(format="png", layout={"width": "100%", "max_width": "780px"},
                              _dom_classes=["sc-explore-figure"])
        self._status, self._metrics, self._code = w.HTML(), w.HTML(), w.HTML()
        self.widget = w.VBox([
            w.HBox([self.scenario, pin, unpin]),
            w.GridBox(list(self.sliders.values()),
                      layout={"grid_template_columns": "repeat(auto-fill, 20.5em)"}),
            self._status, self._image, self._metrics, self._code])
        self.response, self.metrics, self.timing, self._error = None, {}, {}, None
        self._lock = threading.Lock()
        self._scheduler, self._muted = LatestWins(self._run, threaded), False
        self._scheduler.submit(self._values())
        self.wait()
        for control in (*self.sliders.values(), self.scenario):  # a move: run the newest
            control.observe(lambda _: self._muted or self._scheduler.submit(self._values()),
                            names="value")

    def _space(self, label: str) -> DesignSpace:
        if label not in self._spaces:
            self._spaces[label] = DesignSpace(self._controller, self._scenarios[label],
                                              settings=self._settings)
        return self._spaces[label]

    def _values(self) -> tuple[str, dict]:
        """The scenario and the slider values that differ from the base design."""
        return self.scenario.value, {n: s.value for n, s in self.sliders.items()
                                     if s.value != self._base[n]}

    def _run(self, state) -> None:
        label, values = state
        try:
            t0 = time.perf_counter()
            space = self._space(label)
            pt = space.point(values)
            runs = []

            def fly(scenario):
                runs.append(simulate(pt.loop, scenario, engine="casadi", params=pt.params,
                                     **self._numerics))
                return runs[-1]

            try:
                metrics, status = measure(fly, pt.scenario), "ok"
            except SimulationError as exc:
                metrics = dict.fromkeys(METRIC_KEYS, math.nan)
                runs.append(getattr(exc, "response", None))  # how far a diverged run went
                status = str(exc)
            t1 = time.perf_counter()
            self.response, self.metrics = runs[0], metrics
            where = ", ".join(f"{n} = {v:.4g}" for n, v in values.items()) or "base design"
            title = f"{space.controller_name} on {label}: {where}"
            self._redraw(lambda: self._drawing.show(self.response, title))
            self.timing = {"simulate": t1 - t0, "draw": time.perf_counter() - t1}
            self._show_text(space, label, values, status)
            self._error = None
        except Exception as exc:  # shown in the page, re-raised by set()
            self._error = exc
            self._status.value = f"<b style='color:#b00'>error</b>: {html.escape(repr(exc))}"

    def _show_text(self, space, label, values, status) -> None:
        ok = status == "ok"
        t = self.timing
        numerics = numerics_caption(getattr(self.response, "numerics", None) or {})
        self._status.value = (f"<b>{html.escape(status)}</b> &mdash; simulate "
                              f"{t['simulate'] * 1e3:.0f} ms, draw {t['draw'] * 1e3:.0f} ms"
                              f"<br><small>{html.escape(numerics)}</small>")
        rows = [(k, f"{self.metrics[k]:.4g}", METRIC_UNITS[k]) for k in METRIC_KEYS]
        reqs = []
        for _, text, scen, metric, op, thr in REQUIREMENTS:
            met = requirement_met(op, thr, self.metrics[metric]) if ok else False
            mark = {True: "&#10004; pass", False: "&#10008; fail", None: "n/a"}[met]
            reqs.append((html.escape(text), f"{self.metrics[metric]:.4g}", mark,
                         f"(paper: {scen})"))
        self._metrics.value = ("<div style='display:flex;flex-wrap:wrap;gap:1em'>" + _table(rows)
                               + _table(reqs) + "</div>")
        scenario = self._scenarios[label]
        py = python_code(self._controller, scenario, space, values, self._settings,
                         self._numerics)
        cli = command_line(self._controller, scenario, space, values, self._settings)
        self._code.value = (f"<pre>import supercav_ctrl as sc\n{html.escape(py)}\n\n"
                            f"{html.escape(cli)}</pre>")

    def wait(self, timeout: float | None = 60.0):
        """Wait for the runs in progress and pending; returns :attr:`response`."""
        if not self._scheduler.wait(timeout):
            raise TimeoutError(f"the explorer's run did not finish within {timeout} s")
        if self._error is not None:
            raise self._error
        return self.response

    def set(self, **values):
        """Move sliders (name=value; ``scenario=`` a scenario choice) and run, exactly as
        moving them in the page does; returns :attr:`response`."""
        unknown = sorted(set(values) - set(self.sliders) - {"scenario"})
        if unknown:
            raise InputError(f"set: {', '.join(unknown)} is not a slider; sliders: "
                             + ", ".join(self.sliders))
        controls = {**self.sliders, "scenario": self.scenario}
        self._muted = True
        try:
            for name, v in values.items():
                controls[name].value = v
        finally:
            self._muted = False
        self._scheduler.submit(self._values())
        return self.wait()

    def pin(self) -> None:
        """Keep the run drawn as a grey overlay."""
        self._redraw(self._drawing.pin)

    def unpin(self) -> None:
        """Remove the overlays."""
        self._redraw(self._drawing.unpin)

    def _redraw(self, change) -> None:
        with self._lock:  # a button's click (kernel thread) and a run (worker) draw in turn
            change()
            self._image.value = self._drawing.png()

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)


def explore(controller="afosmc", scenario="step", params=None, *, settings=None,
            threaded: bool = True, **numerics) -> Explorer:
    """A live explorer of a controller in Jupyter: sliders, the response, the requirements.

    Parameters
    ----------
    controller : str, callable or python-control system
        A built-in name (``"afosmc"``, ``"stwsmc"``, ``"state-feedback"``), ``FILE.py:FACTORY``,
        your factory or your system (as :class:`~supercav_ctrl.DesignSpace` takes it).
    scenario : str or Scenario
        The scenario first shown (``"step"``, ``"mass_change"``, ``"disturbance"``, or your
        own); the page lets you switch among these.
    params : list of str, or dict of name -> (lo, hi), optional
        The sliders: any name :meth:`DesignSpace.kind` accepts (``"beta"``,
        ``"vehicle.V"``, ``"nominal.m"``, ``"delta_max"``, ``"mass_change"``, your
        controller's python-control parameters; later names such as ``actuator.*`` as
        the design space gains them), over the tuner's default range
        (:func:`~supercav_ctrl.studies.tune.default_bounds`) or the one given.  Default:
        the controller's own parameters and numeric settings.
    settings : dict, optional
        Fixed settings of a built-in controller (``{"switching": "tanh"}``).
    threaded : bool
        Run on a worker thread, newest values first (default); False runs in the
        caller's thread (scripts, tests).
    **numerics
        Numerics options of the casadi engine (``rtol``, ``atol``, ``integrator``, ...:
        :func:`~supercav_ctrl.simulate`).

    Returns
    -------
    Explorer
        ``.widget``, ``.sliders``, ``.figure``, ``.response``, ``.set(**values)``.

    Raises
    ------
    ImportError
        Without ipywidgets: ``python3 -m pip install "supercav_ctrl[interactive]"``.
    """
    return Explorer(controller, scenario, params, dict(settings or {}), threaded, numerics)
