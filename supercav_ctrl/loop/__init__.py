"""The closed loop: reference, scenarios, assembly, and the python-control simulation.

* :mod:`.reference` -- depth command shaping and the pitch reference;
* :mod:`.scenarios` -- the paper's experiments as data;
* :mod:`.signals` -- every signal of the loop: unit, meaning, how figures show it;
* :mod:`.assembly` -- :func:`closed_loop`: any controller wired to the plant;
* :mod:`.hardware` -- :class:`Hardware`: servos, rate limits and delay in the loop;
* :mod:`.response` -- :class:`LoopResponse`, the ``TimeResponseData`` of a run, whose
  ``plot()`` draws the loop's key signals.
"""

from .assembly import LOOP_SIGNALS, SIGNAL_UNITS, ClosedLoop, ScenarioSignals, closed_loop
from .hardware import Hardware
from .reference import ReferenceSpec
from .response import LoopResponse
from .scenarios import Scenario
from .signals import SIGNALS, Signal

__all__ = ["ClosedLoop", "Hardware", "LOOP_SIGNALS", "LoopResponse", "ReferenceSpec", "SIGNALS",
           "SIGNAL_UNITS", "Scenario", "ScenarioSignals", "Signal", "closed_loop"]
