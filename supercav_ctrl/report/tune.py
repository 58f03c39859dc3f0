"""The files of ``supercav-ctrl tune``: ``tune.json``, ``report.csv``, ``history.csv``,
``metadata.json`` and ``response.png`` of a :class:`~supercav_ctrl.TuneResult`."""

from __future__ import annotations

from pathlib import Path

from ..runs.columns import Table
from ..runs.files import metadata, write_json
from .plotting import tune_figure

__all__ = ["REPORT", "HISTORY", "write_result"]

#: ``report.csv``: the start and the optimum on every report scenario.
REPORT = Table("tune", "report.csv", "one report scenario x gains x engine",
               ["scenario", "gains", "engine", "status", "<every metric>", "wall_time", "error"],
               {"gains": ("text", "start (the paper's gains) or tuned (the optimum)"),
                "wall_time": ("s", "wall-clock time of the run")})

#: ``history.csv``: every point the search evaluated.
HISTORY = Table("tune", "history.csv", "one evaluation of the search, in order",
                ["<each free name>", "<the objective>", "cost", "status"],
                {"<each free name>": ("each name's", "the value of each --free name"),
                 "<the objective>": ("the objective's", "the objective (iae, ise or itae) at "
                                                        "the point"),
                 "cost": ("unit of the objective", "penalized cost the search minimizes: the "
                                                   "objective plus 1000 per unit relative "
                                                   "constraint violation; 1e6 for a point "
                                                   "that did not finish")})


def write_result(result, out, *, command_line: str | None = None) -> list[Path]:
    """Write a :class:`~supercav_ctrl.TuneResult`'s files to ``out`` (created).

    Returns the paths written: ``tune.json``, ``report.csv``, ``history.csv``,
    ``metadata.json`` and, if a run of the tuning scenario finished, ``response.png``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "tune.json", result.as_dict())
    history = [{**dict(zip(result.free, h[0], strict=True)), result.objective: h[1],
                "cost": h[2], "status": h[3]} for h in result.history]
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
