"""Fractional-order operators: Oustaloup filters as python-control ``StateSpace`` blocks.

See :mod:`.oustaloup` (filters, banks), :mod:`.grunwald` (the Grunwald-Letnikov
reference), :mod:`.accuracy` (how close a filter is to s^alpha)
and ``docs/fractional.md``.  The Bode figure against the ideal operator,
``plot_bode_vs_ideal``, is drawn by :mod:`supercav_ctrl.report.analysis_plots` and
importable from here.
"""

from .accuracy import ideal_comparison, oustaloup_accuracy, sampled_filter_error
from .grunwald import grunwald_letnikov, grunwald_letnikov_weights
from .oustaloup import (
    CONTROLLER_OUSTALOUP,
    FORMS,
    METHODS,
    OustaloupSettings,
    oustaloup,
    oustaloup_bank,
    oustaloup_zpk,
    zpk_frequency_response,
)

__all__ = ["CONTROLLER_OUSTALOUP", "FORMS", "METHODS", "OustaloupSettings", "grunwald_letnikov",
           "grunwald_letnikov_weights", "ideal_comparison", "oustaloup", "oustaloup_accuracy",
           "oustaloup_bank", "oustaloup_zpk", "plot_bode_vs_ideal", "sampled_filter_error",
           "zpk_frequency_response"]


def __getattr__(name):
    # plot_bode_vs_ideal is drawn in supercav_ctrl.report.analysis_plots (figures live in
    # report); imported when first asked for, as report sits above this package.
    if name == "plot_bode_vs_ideal":
        from ..report.analysis_plots import plot_bode_vs_ideal

        return plot_bode_vs_ideal
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
