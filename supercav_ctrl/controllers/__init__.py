"""Controllers: AFOSMC, STWSMC and the linear state-feedback baseline, and their registry.

Each is an ordinary python-control system (law systems over the math
namespace, and Oustaloup ``StateSpace`` banks), at rest at the zero state; its
gains are python-control parameters.  :mod:`.registry` is the one list of the
built-in controllers and of which of their settings are numeric or structural.
"""

from .afosmc import AFOSMCSettings, afosmc
from .common import ActuatorLimits, NominalModel
from .registry import CONTROLLERS, ControllerSpec, make_controller
from .state_feedback import StateFeedbackSettings, state_feedback
from .stwsmc import STWSMCSettings, stwsmc

__all__ = ["AFOSMCSettings", "afosmc", "ActuatorLimits", "CONTROLLERS", "ControllerSpec",
           "NominalModel", "StateFeedbackSettings", "make_controller", "state_feedback",
           "STWSMCSettings", "stwsmc"]
