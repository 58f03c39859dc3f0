"""Writing results: files (metadata, CSV, JSON) and figures, from data.

Figures: :mod:`.plotting` (responses, the shared captions and panels; also every other
figure's public name, as ``sc.plotting``), :mod:`.study_figures` (sweeps, tuning,
robustness, actuator authority), :mod:`.analysis_plots` (Bode against the ideal
operator, bifurcation).
"""

from . import analysis_plots, plotting, study_figures

__all__ = ["analysis_plots", "plotting", "study_figures"]
