"""supercav_ctrl: control design for a high-speed supercavitating vehicle (dive plane).

The layout follows the architecture, imports flowing one way (``docs/architecture.md``):

* :mod:`.model` -- parameters, math namespaces, the vehicle, its domain of validity;
* :mod:`.fractional` -- Oustaloup filters as ``StateSpace`` blocks;
* :mod:`.controllers` -- AFOSMC, STWSMC, state feedback, and their registry;
* :mod:`.loop` -- reference, scenarios, :func:`closed_loop` for any controller, the
  python-control simulation;
* :mod:`.engine` -- the loop's python-control interconnection compiled by casadi;
* :mod:`.studies` -- runs and metrics, the paper's experiments, sweeps, tuning,
  robustness, bifurcation, feasibility;
* :mod:`.report` -- files and figures;
* :mod:`.export` -- the digital controller as dependency-free C, and its harness;
* :mod:`.interactive` -- :func:`explore`, the live explorer of a Jupyter design session;
* :mod:`.cli` -- the ``supercav-ctrl`` command.
"""

# ruff: noqa: F401, F403 (the imports are the package's public names, ``__all__`` below;
# controllers and loop give theirs by their own ``__all__``, python-control's idiom)
from inspect import ismodule as _ismodule

from . import engine
from ._version import __version__
from .controllers import *
from .engine import compile_system
from .export import export_c
from .fractional import (
    CONTROLLER_OUSTALOUP,
    OustaloupSettings,
    grunwald_letnikov,
    oustaloup,
    oustaloup_bank,
    oustaloup_zpk,
    zpk_frequency_response,
)
from .interactive import explore
from .loop import *
from .loop import scenarios
from .model import (
    INPUTS,
    OUTPUTS,
    STATES,
    VARIANTS,
    Coefficients,
    DivergenceBounds,
    LawSystem,
    SimulationDiverged,
    SimulationFailed,
    Trim,
    VehicleParams,
    lawsys,
    linearize,
    planing_force,
    supercav_plant,
    trim,
)
from .model.discretize import discretize
from .report import plotting
from .runs import metrics
from .runs.simulation import RunResult, run, simulate
from .studies import experiments
from .studies.bifurcation import (
    BIFURCATION_GAIN_SETS,
    BifurcationResult,
    BifurcationSettings,
    bifurcation,
)
from .studies.design import DesignSpace
from .studies.frequency import LinearLoop, linearize_loop, loop_margins
from .studies.robust import RobustResult, robust
from .studies.sweep import SweepTable, sweep
from .studies.tune import TuneResult, tune

#: Every name imported above is public, and of the modules the five imported by name (the
#: subpackages are reached through their own ``__all__``).
__all__ = [
    "__version__",
    "engine",
    "experiments",
    "metrics",
    "plotting",
    "scenarios",
    *(name for name, obj in globals().items() if not name.startswith("_") and not _ismodule(obj)),
]
