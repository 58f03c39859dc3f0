"""Fractional-order operators: Oustaloup filters as python-control ``StateSpace`` blocks.

See :mod:`.oustaloup` (filters, banks), :mod:`.grunwald` (the Grunwald-Letnikov
reference), :mod:`.accuracy` (how close a filter is to s^alpha)
and ``docs/fractional.md``.  The Bode figure against the ideal operator is
``supercav_ctrl.plotting.plot_bode_vs_ideal`` (figures are drawn in
:mod:`supercav_ctrl.report`).
"""

# ruff: noqa: F403 (the names are the modules' own ``__all__``, gathered in ``__all__`` below)
from inspect import ismodule as _ismodule

from .accuracy import *
from .grunwald import *
from .oustaloup import *

#: What the three modules export: every name imported above but the modules themselves.
__all__ = sorted(
    name for name, obj in globals().items() if not name.startswith("_") and not _ismodule(obj)
)
