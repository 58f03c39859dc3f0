"""What every column of every table the toolbox writes means, and its unit (one place).

Each command records, in its ``metadata.json`` under ``files``, the columns of
each CSV it wrote with their unit and meaning (:func:`file_entry`), and
``docs/outputs.md`` is generated from the same tables (:func:`outputs_markdown`;
``python -m supercav_ctrl.runs.columns`` rewrites it).  A column is looked up
by name (:func:`describe`): the fixed names below, the metrics of
:mod:`supercav_ctrl.runs.metrics`, the loop's signals, and the names a study
varies -- ``vehicle.FIELD`` and ``nominal.FIELD`` (from the field documentation
of :class:`~supercav_ctrl.VehicleParams`), a built-in controller's settings
(from its settings dataclass), ``mass_change``, ``disturbance``, ``depth``,
``delta_max``.

Units: SI (m, s, rad, kg, N), ``-`` for a dimensionless number, ``%`` for a
percentage, ``text`` for words (names, statuses, messages), ``bool`` for
True/False.  Cells: numbers in their shortest round-trip form; ``nan`` for a
quantity undefined on that row, ``inf`` for one that was never reached (a
settling time of a run that never settles); an empty cell only in a text column.
"""

from __future__ import annotations

import functools
import inspect
import re

from ..loop.assembly import SIGNAL_UNITS

__all__ = ["describe", "describe_columns", "file_entry", "field_docs", "OUTPUT_FILES",
           "outputs_markdown"]

#: Signals of the closed loop (``response.csv``; the rows a study records): the loop's own
#: table of units and meanings, and the time.
SIGNALS = {"time": ("s", "time since the start of the run"), **SIGNAL_UNITS}

#: Names of the study axes that are not parameters of a block (docs of DesignSpace).
AXES = {
    "disturbance": ("N", "vertical disturbance force from the scenario's dist_start"),
    "depth": ("m", "depth command of the step"),
    "delta_max": ("rad", "deflection limit of both surfaces (actuators and allocation)"),
    "delta_e_max": ("rad", "fin deflection limit"),
    "delta_c_max": ("rad", "cavitator deflection limit"),
    "wb": ("rad/s", "lower edge of the Oustaloup band"),
    "wh": ("rad/s", "upper edge of the Oustaloup band"),
    "N": ("-", "Oustaloup order (2N + 1 poles and zeros)"),
}

#: The columns of study tables that are neither signals, metrics nor axes.
FIXED = {
    # every study table
    "status": ("text", "ok (finished), diverged (left the model's domain: see error) or "
                       "failed (the solver gave up: see error)"),
    "error": ("text", "why a point did not finish (empty when ok; the column is left out "
                      "when every point finished)"),
    "message": ("text", "why a run did not finish (left out when every run finished)"),
    "scenario": ("text", "scenario name (step, mass_change, disturbance, ...)"),
    "controller": ("text", "controller name"),
    "engine": ("text", "simulation engine (casadi or python-control)"),
    "sample": ("-", "index of the sample in the seeded sequence (0, 1, ...)"),
    # reproduce
    "paper_iae": ("m s", "the paper's Table 1 IAE for this scenario and controller (nan: "
                         "not in the paper)"),
    "paper_ise": ("m^2 s", "the paper's Table 1 ISE (nan: not in the paper)"),
    "requirement": ("text", "key of the paper's design requirement"),
    "description": ("text", "the requirement in words"),
    "metric": ("text", "the metric the requirement bounds (a column of table1.csv)"),
    "test": ("text", "comparison the metric must pass: <, <=, > or >="),
    "threshold": ("unit of the metric", "the bound of the requirement"),
    "unit": ("text", "unit of the metric and of the threshold"),
    "planing": ("bool", "planing force on (True) or switched off (False)"),
    "reference": ("text", "raw step, or the designed (shaped) reference"),
    "overshoot_trend": ("text", "how the overshoot changes as beta grows: grows, falls, flat "
                                "or mixed"),
    "rise_trend": ("text", "how the rise time changes as beta grows"),
    # tune
    "gains": ("text", "start (the paper's gains) or tuned (the optimum)"),
    "wall_time": ("s", "wall-clock time of the run"),
    "cost": ("unit of the objective", "penalized cost the search minimizes: the objective "
                                      "plus 1000 per unit relative constraint violation; "
                                      "1e6 for a point that did not finish"),
    # fractional
    "alpha": ("-", "fractional order of s^alpha"),
    "method": ("text", "Oustaloup recursion: oustaloup (classical) or refined"),
    "b": ("-", "refined method's parameter b (nan for the classical method; the column is "
               "left out when no row is refined)"),
    "d": ("-", "refined method's parameter d (as b)"),
    "form": ("text", "state-space realization of the filter (modal, zpk, ...)"),
    "n_states": ("-", "states of the StateSpace block"),
    "max_mag_err_db_inner": ("dB", "largest |magnitude error| against (j omega)^alpha over "
                                   "the inner band [10 wb, wh/10] (nan if empty)"),
    "max_phase_err_deg_inner": ("deg", "largest |phase error| over the inner band"),
    "max_mag_err_db_centre": ("dB", "largest |magnitude error| over the centre two decades "
                                    "[wc/10, 10 wc], wc = sqrt(wb wh)"),
    "max_phase_err_deg_centre": ("deg", "largest |phase error| over the centre two decades"),
    "signal_lo": ("rad/s", "lower edge of --signal-band (this and the three columns after "
                           "it only with --signal-band)"),
    "signal_hi": ("rad/s", "upper edge of --signal-band"),
    "max_mag_err_db_signal": ("dB", "largest |magnitude error| over --signal-band"),
    "max_phase_err_deg_signal": ("deg", "largest |phase error| over --signal-band"),
    "centre_mag_err_db": ("dB", "magnitude error at wc (ideal 0)"),
    "centre_slope_db_per_decade": ("dB/decade", "magnitude slope at wc (ideal 20 alpha)"),
    "centre_phase_deg": ("deg", "phase at wc (ideal 90 alpha)"),
    "window_t0": ("s", "start of the time window of the step and ramp checks"),
    "window_t1": ("s", "end of the time window of the step and ramp checks"),
    "step_rel_err": ("-", "largest relative error of the step response against "
                          "t^-alpha / Gamma(1 - alpha) over the window"),
    "ramp_rel_err": ("-", "largest relative error of the ramp response against "
                          "t^(1-alpha) / Gamma(2 - alpha) over the window"),
    "realization_rel_err": ("-", "max |G_ss - G_zpk| / |G_zpk| over [wb, wh]: StateSpace "
                                 "block against the zpk product"),
    "hf_gain": ("-", "|G(j inf)| of the filter"),
    "dc_gain": ("-", "|G(0)| of the filter"),
    "slowest_pole": ("rad/s", "smallest pole magnitude"),
    "fastest_pole": ("rad/s", "largest pole magnitude"),
    # bifurcation
    "gain_set": ("text", "gain set of the controlled vehicle (default, soft, ...)"),
    "mass_kg": ("kg", "total mass of the vehicle"),
    "mass_change_kg": ("kg", "total mass minus the nominal mass"),
    "seed": ("-", "initial condition: 0 = level flight, k > 0 the k-th seeded perturbation"),
    "z0": ("m", "initial depth deviation"),
    "w0": ("m/s", "initial heave velocity"),
    "theta0": ("rad", "initial pitch angle"),
    "q0": ("rad/s", "initial pitch rate"),
    "classification": ("text", "equilibrium, periodic, other or diverged (after the "
                               "transient)"),
    "trend": ("text", "steady, decaying, repeating, growing or irregular (amplitude of w "
                      "after the transient)"),
    "diverged_at_s": ("s", "time the run left the model's domain (nan if it did not)"),
    "diverged_reason": ("text", "which bound it crossed (empty if it did not)"),
    "n_w_extrema": ("-", "number of distinct extrema of w after the transient"),
    "w_extrema": ("m/s", "the distinct extrema of w after the transient, ';'-separated "
                         "(empty: no motion recorded)"),
    "w_min": ("m/s", "smallest w after the transient (or on the orbit)"),
    "w_max": ("m/s", "largest w after the transient (or on the orbit)"),
    "period_s": ("s", "period of the oscillation (nan if none)"),
    "maxima_per_period": ("-", "maxima of w per period"),
    "orbit_converged": ("bool", "the shooting method converged on a periodic orbit"),
    "orbit_period_s": ("s", "period of the converged orbit"),
    "orbit_residual": ("-", "residual of the shooting method"),
    "floquet_multipliers": ("-", "Floquet multipliers of the orbit, ';'-separated (empty "
                                 "unless an orbit converged)"),
    "floquet_max_nontrivial": ("-", "largest modulus of the non-trivial multipliers (< 1: "
                                    "stable orbit)"),
    "limit_cycle_stable": ("bool", "the orbit is stable (empty unless shooting converged)"),
    "max_abs_wc_transient": ("m/s", "largest |w_c| (transom immersion speed) in the "
                                    "transient"),
    "planed_in_transient": ("bool", "the transom planed during the transient"),
    "max_abs_wc_late": ("m/s", "largest |w_c| after the transient"),
    "final_z": ("m", "depth at the end"),
    "final_w": ("m/s", "heave velocity at the end"),
    "final_theta": ("rad", "pitch angle at the end"),
    "final_q": ("rad/s", "pitch rate at the end"),
    "distance_to_equilibrium": ("-", "largest difference of a state from the equilibrium at "
                                     "the end, in that state's unit"),
    "converged": ("bool", "the equilibrium's root solve converged"),
    "residual": ("-", "residual of the root solve (or of the orbit)"),
    "z_eq": ("m", "equilibrium depth deviation"),
    "w_eq": ("m/s", "equilibrium heave velocity"),
    "theta_eq": ("rad", "equilibrium pitch angle"),
    "q_eq": ("rad/s", "equilibrium pitch rate"),
    "wc_eq": ("m/s", "equilibrium transom immersion speed w_c"),
    "planing_onset": ("m/s", "|w_c| at which the transom starts to plane"),
    "kink_margin": ("m/s", "planing onset minus |w_c| at the equilibrium (distance to the "
                           "kink of the planing force)"),
    "tail_in_cavity": ("bool", "the transom is inside the cavity at the equilibrium"),
    "delta_e_eq": ("rad", "fin deflection at the equilibrium"),
    "delta_c_eq": ("rad", "cavitator deflection at the equilibrium"),
    "at_limit": ("bool", "a deflection is at its limit at the equilibrium"),
    "max_real_eig": ("1/s", "largest real part of the equilibrium's eigenvalues"),
    "stable": ("bool", "the equilibrium (or orbit) is asymptotically stable"),
    "edge_w0": ("m/s", "critical initial heave velocity from level flight (nan if level "
                       "flight itself is lost or nothing is lost up to --edge-w0-max)"),
    "orbit_found": ("bool", "a periodic orbit was found"),
    "orbit_method": ("text", "how it was found: edge (tracking) or continuation"),
    "frequency_hz": ("Hz", "frequency of the orbit"),
    "wc_max": ("m/s", "largest w_c on the orbit"),
    "wc_min": ("m/s", "smallest w_c on the orbit"),
    "tail_slap": ("bool", "the transom planes on both sides of the cavity along the orbit"),
    "planing_fraction": ("-", "fraction of the period spent planing"),
    "saturated_fraction": ("-", "fraction of the period with a deflection at its limit"),
    "trivial_multiplier": ("-", "the multiplier of the flow direction (ideally 1)"),
    "iterations": ("-", "iterations of the shooting method"),
}

#: Text columns of the bifurcation tables that stay empty on a row where they do not apply
#: (no divergence, no oscillation, no converged orbit) -- in a small study possibly on every
#: row; the tables keep them so that their columns do not depend on what the study found.
CONDITIONAL = ("diverged_reason", "w_extrema", "floquet_multipliers", "limit_cycle_stable")

_REQUIREMENT_PASS = "pass, fail (a failed or diverged run fails) or n/a (metric undefined)"


@functools.cache
def field_docs(cls) -> dict:
    """``{field: documentation}`` of a dataclass (the strings under its fields, read by
    :func:`supercav_ctrl.model.fielddoc.field_docs`), spaces collapsed."""
    from ..model.fielddoc import field_docs as read

    return {name: " ".join(doc.split()) for name, (_t, _d, doc) in read(cls).items() if doc}


#: The unit of a field whose documentation states none.
UNSTATED = "not stated"


def _unit_and_meaning(doc: str) -> tuple[str, str]:
    """The unit in the first ``[...]`` of a field's documentation and the documentation
    without it."""
    m = re.search(r"\[([^\]]+)\]", doc)
    unit = m.group(1) if m else UNSTATED
    text = (doc[:m.start()].rstrip() + doc[m.end():]) if m else doc
    return unit, " ".join(text.replace("``", "").split()).rstrip(".")


def _settings_classes() -> list:
    from ..controllers.registry import CONTROLLERS

    return [spec.settings for spec in CONTROLLERS.values()]



def _metric(name: str):
    from ..runs.metrics import METRIC_DEFINITIONS

    return METRIC_DEFINITIONS.get(name)


def describe(name: str, *, settings=None) -> dict:
    """``{"unit": ..., "meaning": ...}`` of a column.

    Parameters
    ----------
    name : str
        The column name.
    settings : type, optional
        The settings dataclass of the controller of the study, for its gains
        (default: looked up among the built-in controllers).

    Raises
    ------
    KeyError
        For a name none of the tables knows.
    """
    if name in FIXED:
        return _entry(*FIXED[name])
    if (m := _metric(name)) is not None:
        return _entry(*m)
    if name in SIGNALS:
        return _entry(*SIGNALS[name])
    if name in AXES:
        return _entry(*AXES[name])
    head, dot, field = name.partition(".")
    if dot and head in ("vehicle", "nominal"):
        from ..model.params import VehicleParams

        doc = field_docs(VehicleParams).get(field)
        if doc is None:
            raise KeyError(name)
        unit, meaning = _unit_and_meaning(doc)
        who = "the vehicle flown" if head == "vehicle" else "the controller's design model"
        return _entry(unit, f"{meaning} ({who})")
    for suffix, what in (("_python_control", "the same, re-simulated with python-control "
                                             "(nan where not re-simulated)"),):
        if name.endswith(suffix) and (m := _metric(name[:-len(suffix)])) is not None:
            return _entry(m[0], f"{name[:-len(suffix)]}: {what}")
    if (mt := re.fullmatch(r"(\w+)_beta=([0-9.eE+-]+)", name)) and (m := _metric(mt[1])):
        return _entry(m[0], f"{mt[1]} with beta = {mt[2]}")
    if name.startswith("pass_"):
        return _entry("text", f"requirement {name[5:]}: {_REQUIREMENT_PASS}"
                      if name != "pass_all" else "all requirements: fail if any fails, "
                      "else pass if any passes, else n/a")
    if (mt := re.fullmatch(r"eig(\d+)_(real|imag)", name)):
        return _entry("1/s", f"{mt[2]} part of the {mt[1]}-th eigenvalue of the equilibrium "
                             f"(sorted by decreasing real part; nan if the solve failed)")
    if (mt := re.fullmatch(r"(.+)_(value|pass)", name)):
        if mt[2] == "value":
            return _entry("unit of the metric", f"the metric measured for {mt[1]} (nan: the "
                                                f"run did not finish)")
        return _entry("text", f"{mt[1]}: {_REQUIREMENT_PASS}")
    for cls in ([settings] if settings is not None else []) + _settings_classes():
        doc = field_docs(cls).get(name)
        if doc is not None:
            unit, meaning = _unit_and_meaning(doc)
            return _entry(unit, f"controller setting: {meaning}")
    raise KeyError(name)


def _entry(unit: str, meaning: str) -> dict:
    return {"unit": unit, "meaning": meaning}


def describe_columns(names, *, settings=None) -> dict:
    """``{name: {"unit", "meaning"}}`` for the columns of a table; a name no table knows
    (a parameter of a user's controller) is described as such."""
    out = {}
    for n in names:
        try:
            out[n] = describe(n, settings=settings)
        except KeyError:
            out[n] = _entry("as defined by the controller", f"parameter {n!r} of the "
                            "controller (not a built-in name)")
    return out


#: Every table a command writes, as declared (:class:`Table`), in declaration order.
TABLES: list = []


class Table:
    """A table a command writes, declared once by the code that writes it.

    Parameters
    ----------
    command : str
        The command that writes it (``metadata.json`` and ``docs/outputs.md`` group by it).
    name : str
        Its file name.
    row : str
        What a row is.
    columns : list of str
        Its columns in order: names, or patterns in angle brackets for a family
        (``"<every metric>"``: :data:`~.metrics.METRIC_KEYS`; others, such as
        ``"<each grid name>"``, are given to :meth:`names` by the writer).
    own : dict, optional
        ``{column: (unit, meaning)}`` of columns only this table has (the others are
        described by :func:`describe`).
    """

    def __init__(self, command: str, name: str, row: str, columns, own=None):
        self.command, self.name, self.row = command, name, row
        self.columns, self.own = list(columns), dict(own or {})
        TABLES.append(self)

    def names(self, *families) -> list[str]:
        """The column names, ``<every metric>`` expanded and each other pattern, in order,
        replaced by the next of ``families``."""
        from .metrics import METRIC_KEYS

        given, out = iter(families), []
        for c in self.columns:
            if c == "<every metric>":
                out += METRIC_KEYS
            elif "<" in c:
                out += list(next(given))
            else:
                out.append(c)
        return out

    def describe(self, column: str, *, settings=None) -> dict:
        """``{"unit", "meaning"}`` of one of its columns."""
        if column in self.own:
            return _entry(*self.own[column])
        return describe_columns([column], settings=settings)[column]

    def entry(self, columns, *, settings=None) -> dict:
        """Its ``metadata.json`` entry: what a row is and each of ``columns`` (a built-in
        controller's gains those of ``settings``, a name of one)."""
        from ..controllers.registry import CONTROLLERS

        spec = CONTROLLERS.get(settings) if isinstance(settings, str) else None
        cls = spec.settings if spec else None
        return {"rows": self.row, "columns": {c: self.describe(c, settings=cls)
                                              for c in columns}}


def file_entry(command: str, name: str, columns, *, controller=None) -> dict:
    """The ``metadata.json`` entry of the CSV ``name`` a ``command`` wrote: what a row
    is (:data:`OUTPUT_FILES`) and each of its ``columns`` (the gains those of the
    built-in ``controller``, by name, if it is one)."""
    from ..controllers.registry import CONTROLLERS

    spec = CONTROLLERS.get(controller) if isinstance(controller, str) else None
    return {"rows": OUTPUT_FILES[command][name][0],
            "columns": describe_columns(columns, settings=spec.settings if spec else None)}


#: The tables each command writes: ``{command: {file: (a row is, [columns or patterns])}}``;
#: a pattern in angle brackets stands for a family of columns.
OUTPUT_FILES = {
    "simulate": {
        "response.csv": ("one output sample of the run", ["time", "<every loop output>"]),
    },
    "reproduce": {
        "table1.csv": ("one scenario x controller of the paper's experiments (raw step)",
                       ["scenario", "controller", "status", "<every metric>", "paper_iae",
                        "paper_ise", "message"]),
        "table1_designed.csv": ("the same with the designed (shaped) reference",
                                ["<as table1.csv>"]),
        "spec.csv": ("one design requirement of the paper",
                     ["requirement", "description", "scenario", "metric", "test", "threshold",
                      "unit", "afosmc_value", "afosmc_pass", "stwsmc_value", "stwsmc_pass"]),
        "spec_designed.csv": ("the same with the designed reference", ["<as spec.csv>"]),
        "authority.csv": ("one controller x deflection limit on the raw 3 m step",
                          ["controller", "delta_max", "status", "iae", "ise", "settling_time",
                           "overshoot", "rise_time", "time_saturated", "max_deflection",
                           "peak_planing_force", "paper_iae", "paper_ise", "error",
                           "iae_python_control", "ise_python_control",
                           "settling_time_python_control", "overshoot_python_control"]),
        "authority_beta.csv": ("one planing x reference x deflection limit: the AFOSMC's beta "
                               "trend", ["planing", "reference", "delta_max",
                                         "<metric>_beta=<beta>", "overshoot_trend",
                                         "rise_trend"]),
    },
    "sweep": {
        "sweep.csv": ("one grid point", ["<each grid name>", "<every metric>", "status",
                                         "error"]),
    },
    "tune": {
        "report.csv": ("one report scenario x gains x engine",
                       ["scenario", "gains", "engine", "status", "<every metric>",
                        "wall_time", "error"]),
        "history.csv": ("one evaluation of the search, in order",
                        ["<each free name>", "<the objective>", "cost", "status"]),
    },
    "robust": {
        "samples.csv": ("one sample of the uncertainty box",
                        ["sample", "<each uncertain name>", "<every metric>",
                         "pass_<requirement>", "pass_all", "status", "error"]),
    },
    "fractional": {
        "accuracy.csv": ("one order x method x N",
                         ["alpha", "method", "N", "wb", "wh", "b", "d", "form", "n_states",
                          "max_mag_err_db_inner", "max_phase_err_deg_inner",
                          "max_mag_err_db_centre", "max_phase_err_deg_centre",
                          "signal_lo", "signal_hi", "max_mag_err_db_signal",
                          "max_phase_err_deg_signal", "centre_mag_err_db",
                          "centre_slope_db_per_decade", "centre_phase_deg", "window_t0",
                          "window_t1", "step_rel_err", "ramp_rel_err", "realization_rel_err",
                          "hf_gain", "dc_gain", "slowest_pole", "fastest_pole"]),
    },
    "bifurcation": {
        "bifurcation.csv": ("one gain set x mass x initial condition",
                            ["gain_set", "mass_kg", "mass_change_kg", "seed", "z0", "w0",
                             "theta0", "q0", "classification", "trend", "diverged_at_s",
                             "diverged_reason", "n_w_extrema", "w_extrema", "w_min", "w_max",
                             "period_s", "maxima_per_period", "orbit_converged",
                             "orbit_period_s", "orbit_residual", "floquet_multipliers",
                             "floquet_max_nontrivial", "limit_cycle_stable",
                             "max_abs_wc_transient", "planed_in_transient", "max_abs_wc_late",
                             "final_z", "final_w", "final_theta", "final_q",
                             "distance_to_equilibrium"]),
        "extrema.csv": ("one point of the diagram",
                        ["gain_set", "mass_kg", "seed", "classification", "w"]),
        "eigenvalues.csv": ("one gain set x mass: the equilibrium and its eigenvalues",
                            ["gain_set", "mass_kg", "mass_change_kg", "converged", "residual",
                             "z_eq", "w_eq", "theta_eq", "q_eq", "wc_eq", "planing_onset",
                             "kink_margin", "tail_in_cavity", "delta_e_eq", "delta_c_eq",
                             "at_limit", "max_real_eig", "stable", "eig<k>_real",
                             "eig<k>_imag"]),
        "orbits.csv": ("one gain set x mass: the periodic orbit",
                       ["gain_set", "mass_kg", "mass_change_kg", "edge_w0", "orbit_found",
                        "orbit_method", "period_s", "frequency_hz", "w_max", "w_min", "wc_max",
                        "wc_min", "tail_slap", "planing_fraction", "saturated_fraction",
                        "n_w_extrema", "w_extrema", "z0", "w0", "theta0", "q0",
                        "floquet_multipliers", "trivial_multiplier",
                        "floquet_max_nontrivial", "stable", "residual", "iterations"]),
    },
}

_PATTERNS = {
    "<every loop output>": "the closed loop's outputs: the signals below that the "
                           "controller has",
    "<every metric>": "the metrics below",
    "<each grid name>": "the value of each --grid name at the point (see the names a study "
                        "varies)",
    "<each free name>": "the value of each --free name",
    "<each uncertain name>": "the value of each --uncertain name drawn for the sample",
    "<the objective>": "the objective (iae, ise or itae) at the point",
    "pass_<requirement>": "requirement <requirement>: " + _REQUIREMENT_PASS,
    "<metric>_beta=<beta>": "the metric with beta = <beta>, for beta in 0.01, 0.05, 0.1, "
                            "0.2, 0.3 and the metrics overshoot, rise_time, settling_time, "
                            "iae",
    "eig<k>_real": "real part of the k-th eigenvalue (k = 1...4, decreasing real part) [1/s]",
    "eig<k>_imag": "its imaginary part [1/s]",
    "<as table1.csv>": "the columns of table1.csv",
    "<as spec.csv>": "the columns of spec.csv",
}


def _md_row(name, entry) -> str:
    def cell(text):
        return str(text).replace("|", "\\|")

    return f"| `{name}` | {cell(entry['unit'])} | {cell(entry['meaning'])} |"


def outputs_markdown() -> str:
    """``docs/outputs.md``: per command and file, what a row is and each column."""
    from ..model.params import VehicleParams
    from ..runs.metrics import METRIC_DEFINITIONS

    lines = ["# Output files", "",
             "<!-- Generated by `python -m supercav_ctrl.runs.columns` from "
             "supercav_ctrl/report/columns.py; edit there. -->", "",
             "Every command writes `metadata.json` beside its tables: the versions of the "
             "toolbox and its libraries, the source revision (`git`), the inputs, the numerics "
             "and, under `files`, each CSV's columns with their unit and meaning (the tables "
             "below).", "",
             inspect.getdoc(__import__(__name__, fromlist=["_"])).split("\n\n")[2], ""]
    for command, files in OUTPUT_FILES.items():
        lines += [f"## `supercav-ctrl {command}`", ""]
        for fname, (row, columns) in files.items():
            lines += [f"### `{fname}`", "", f"A row: {row}.", "", "| column | unit | meaning |",
                      "|---|---|---|"]
            for c in columns:
                if c in _PATTERNS:
                    lines.append(f"| {c} | | {_PATTERNS[c]} |")
                else:
                    lines.append(_md_row(c, describe(c)))
            lines.append("")
    lines += ["## Metrics", "", "Defined in `supercav_ctrl/studies/metrics.py`.", "",
              "| column | unit | meaning |", "|---|---|---|"]
    lines += [_md_row(k, _entry(*v)) for k, v in METRIC_DEFINITIONS.items()]
    lines += ["", "## Signals", "", "| column | unit | meaning |", "|---|---|---|"]
    lines += [_md_row(k, _entry(*v)) for k, v in SIGNALS.items()]
    lines += ["", "## Names a study varies", "",
              "Grid axes of `sweep`, free names of `tune`, uncertain names of `robust`.", "",
              "| column | unit | meaning |", "|---|---|---|"]
    lines += [_md_row(k, describe(k)) for k in ("mass_change", *AXES)]
    lines += [_md_row(f"vehicle.{f}", describe(f"vehicle.{f}"))
              for f in field_docs(VehicleParams)]
    lines += ["| `nominal.FIELD` | as vehicle.FIELD | the same field of the controller's "
              "design model |"]
    from ..controllers.registry import CONTROLLERS

    for name, spec in CONTROLLERS.items():
        for f in spec.numeric():
            if f in AXES:
                continue
            entry = describe(f, settings=spec.settings)
            lines.append(_md_row(f, entry).replace(f"| `{f}` |", f"| `{f}` ({name}) |", 1))
    lines += ["| a user's parameter | as its controller defines | a python-control "
              "parameter of a user's controller |", ""]
    return "\n".join(lines)


if __name__ == "__main__":  # python -m supercav_ctrl.runs.columns [PATH]
    import sys
    from pathlib import Path

    path = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/outputs.md")
    path.write_text(outputs_markdown())
    print(f"wrote {path}")
