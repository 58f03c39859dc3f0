"""The files of ``supercav-ctrl simulate``: ``response.csv``, ``metrics.json``,
``metadata.json`` and ``response.png`` of one run."""

from __future__ import annotations

from pathlib import Path

from ..loop.signals import SIGNALS
from ..runs.columns import Table
from ..runs.files import metadata, write_json
from ..runs.metrics import METRIC_UNITS

__all__ = ["RESPONSE", "write_run"]

#: ``response.csv``: the run's signals, in the order of the signal table.
RESPONSE = Table("simulate", "response.csv", "one output sample of the run",
                 ["time", "<every loop output>"])

#: Panels of ``response.png``.
PANELS = ("z", "w", "theta", "q", "delta_e", "delta_c")


def write_run(out, result, *, settings: dict, command_line: str | None = None) -> list[str]:
    """Write a :class:`~supercav_ctrl.RunResult`'s files to ``out``; returns their names.

    Parameters
    ----------
    out : path
        An existing directory.
    result : RunResult
        The run (its signals, metrics, numerics and scenario).
    settings : dict
        The controller's settings as given (recorded in ``metadata.json``).
    command_line : str, optional
        The command that made the run, as typed.
    """
    from .plotting import numerics_caption, plot_signals, save_figure

    out, sig, files = Path(out), result.signals, {}
    if sig:
        outputs = [c for c in SIGNALS if c in sig and c != "time"]
        outputs += [c for c in sig if c not in SIGNALS]  # a user's controller's own outputs
        rows = [dict(zip(sig, values, strict=True)) for values in zip(*sig.values(), strict=True)]
        files[RESPONSE.name] = RESPONSE.write(out, rows, outputs)
    write_json(out / "metrics.json", {
        "status": result.status, "message": result.message, "time_reached": result.time_reached,
        **result.metrics, "units": METRIC_UNITS})
    write_json(out / "metadata.json", metadata(
        command="simulate", command_line=command_line, controller=result.controller,
        controller_options=settings, scenario=result.scenario.as_dict(),
        numerics=result.numerics, files=files))
    written = [*files, "metrics.json", "metadata.json"]
    if sig:
        fig = plot_signals({result.controller: sig}, PANELS,
                           title=f"{result.controller} — {result.scenario.name} "
                                 f"({result.status})",
                           caption=numerics_caption(result.numerics))
        save_figure(fig, out / "response.png", dpi=110)
        written.append("response.png")
    return written
