"""The files of ``supercav-ctrl tune``: ``tune.json``, ``report.csv``, ``history.csv``,
``metadata.json`` and ``response.png`` of a :class:`~supercav_ctrl.TuneResult`."""

from __future__ import annotations

from pathlib import Path

from ..runs.files import metadata, write_json
from ..studies.tune import HISTORY, REPORT
from .plotting import tune_figure

__all__ = ["REPORT", "HISTORY", "write_result"]


def write_result(result, out, *, command_line: str | None = None) -> list[Path]:
    """Write a :class:`~supercav_ctrl.TuneResult`'s files to ``out`` (created).

    Returns the paths written: ``tune.json``, ``report.csv``, ``history.csv``,
    ``metadata.json`` and, if a run of the tuning scenario finished, ``response.png``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "tune.json", result.as_dict())
    names = HISTORY.names(result.free, [result.objective])
    history = [dict(zip(names, (*values, *rest), strict=True))
               for values, *rest in result.history]
    files = {REPORT.name: REPORT.write(out, result.report, settings=result.controller),
             HISTORY.name: HISTORY.write(out, history, result.free, [result.objective],
                                         settings=result.controller)}
    write_json(out / "metadata.json", metadata(
        command="tune", command_line=command_line, controller=result.controller,
        scenario=result.scenario, objective=result.objective, free=list(result.free),
        bounds=result.bounds, constraints=list(result.constraints), search=result.search,
        evaluations=result.evaluations, wall_time=result.wall_time, message=result.message,
        tuned_settings=result.settings, tuned_params=result.as_dict()["params"], files=files))
    paths = [out / n for n in ("tune.json", *files, "metadata.json")]
    if tune_figure(result, out / "response.png") is not None:
        paths.append(out / "response.png")
    return paths
