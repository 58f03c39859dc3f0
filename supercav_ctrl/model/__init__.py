"""The vehicle model: parameters, math namespaces, equations of motion, domain of validity.

* :mod:`.params` -- :class:`VehicleParams` (the paper's Table 2) and the derived coefficients;
* :mod:`.ops` -- the math namespaces the equations are written over (numpy, floats, casadi);
* :mod:`.lawsys` -- :class:`LawSystem`, a python-control system built from one law over ``ops``;
* :mod:`.vehicle` -- the dive-plane equations, the plant, trim and linearization;
* :mod:`.domain` -- where the model holds, and the divergence verdict.
"""

from .domain import DivergenceBounds, SimulationDiverged, SimulationFailed
from .lawsys import LawSystem, lawsys
from .ops import NUMPY, SCALAR, casadi_ops
from .params import Coefficients, VehicleParams
from .vehicle import (
    INPUTS,
    OUTPUTS,
    STATES,
    VARIANTS,
    Trim,
    VehiclePlant,
    linearize,
    planing_force,
    planing_velocity,
    supercav_plant,
    trim,
)

__all__ = ["Coefficients", "DivergenceBounds", "INPUTS", "LawSystem", "NUMPY", "OUTPUTS",
           "SCALAR", "STATES", "SimulationDiverged", "SimulationFailed", "Trim", "VARIANTS",
           "VehicleParams", "VehiclePlant", "casadi_ops", "lawsys", "linearize",
           "planing_force", "planing_velocity", "supercav_plant", "trim"]
