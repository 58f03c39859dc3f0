"""The closed loop: reference, scenarios, assembly, and the python-control simulation.

* :mod:`.reference` -- depth command shaping and the pitch reference;
* :mod:`.scenarios` -- the paper's experiments as data;
* :mod:`.assembly` -- :func:`closed_loop`: any controller wired to the plant;
* :mod:`.simulate` -- ``input_output_response`` on the loop (the reference path).
"""

from .assembly import LOOP_SIGNALS, SIGNAL_UNITS, ClosedLoop, ScenarioSignals, closed_loop
from .reference import ReferenceSpec
from .scenarios import Scenario

__all__ = ["ClosedLoop", "LOOP_SIGNALS", "ReferenceSpec", "SIGNAL_UNITS", "Scenario",
           "ScenarioSignals", "closed_loop"]
