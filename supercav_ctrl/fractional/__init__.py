"""Fractional-order operators: Oustaloup filters as python-control ``StateSpace`` blocks.

See :mod:`.oustaloup` (filters, banks, the Grunwald-Letnikov reference, accuracy)
and ``docs/fractional.md``.
"""

from .oustaloup import (
    CONTROLLER_OUSTALOUP,
    FORMS,
    METHODS,
    OustaloupSettings,
    grunwald_letnikov,
    grunwald_letnikov_weights,
    oustaloup,
    oustaloup_accuracy,
    oustaloup_bank,
    oustaloup_zpk,
    plot_bode_vs_ideal,
    sampled_filter_error,
    zpk_frequency_response,
)

__all__ = ["CONTROLLER_OUSTALOUP", "FORMS", "METHODS", "OustaloupSettings", "grunwald_letnikov",
           "grunwald_letnikov_weights", "oustaloup", "oustaloup_accuracy", "oustaloup_bank",
           "oustaloup_zpk", "plot_bode_vs_ideal", "sampled_filter_error",
           "zpk_frequency_response"]
