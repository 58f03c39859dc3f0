"""Fractional-order operators: Oustaloup filters as python-control ``StateSpace`` blocks.

See :mod:`.oustaloup` (filters, banks), :mod:`.grunwald` (the Grunwald-Letnikov
reference), :mod:`.accuracy` (how close a filter is to s^alpha)
and ``docs/fractional.md``.  The Bode figure against the ideal operator is
``supercav_ctrl.plotting.plot_bode_vs_ideal`` (figures are drawn in
:mod:`supercav_ctrl.report`).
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
           "oustaloup_bank", "oustaloup_zpk", "sampled_filter_error",
           "zpk_frequency_response"]

