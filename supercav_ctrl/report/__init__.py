"""Writing results: each command's files (tables, JSON, figures, Markdown), from data.

Figures: :mod:`.plotting` (responses, the shared captions and panels; also every other
figure's public name, as ``sc.plotting``), :mod:`.study_figures` (sweeps, tuning,
robustness, actuator authority), :mod:`.analysis_plots` (Bode against the ideal
operator, bifurcation).

Files, one module per command that writes them (with the declarations of the tables
they write, :class:`~supercav_ctrl.runs.columns.Table`): :mod:`.simulate`,
:mod:`.reproduce`, :mod:`.tune`, :mod:`.fractional`, :mod:`.bifurcation`; ``sweep`` and
``robust`` write their tables as they run (:class:`~supercav_ctrl.runs.store.TableStore`)
and their figures with :mod:`.study_figures`.  :mod:`.outputs` generates
``docs/outputs.md`` from every declaration.  The Markdown tables the commands print and
the reports carry are :func:`~supercav_ctrl.runs.files.markdown_table`'s.
"""

from . import analysis_plots, plotting, study_figures

__all__ = ["analysis_plots", "plotting", "study_figures"]
