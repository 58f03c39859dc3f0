"""The casadi engine: the python-control loop compiled, for thousands of closed-loop runs.

python-control is the toolbox's face; this package is its engine.  It reads
the loop's python-control interconnection itself and evaluates every block's
equations on casadi symbols -- no second copy -- then integrates with cvodes
(or a fixed-step scheme for sampled-data loops and the ideal ``sign``).
``docs/engine.md`` describes it, with the agreement and speed measured
against the python-control path.

* :func:`compile_system` -- a python-control system as casadi functions;
* :func:`compiled_system` -- a loop on a scenario as one compiled python-control system;
* :class:`Simulator` -- the compiled functions for one loop structure and time grid;
* :class:`Runner` -- a simulator's compiled runs of many parameter points at once;
* :mod:`.cache` -- loops compiled to C kept on disk (:func:`cache_dir`, :func:`clear_cache`).
"""

from .cache import c_compiler, cache_dir, clear_cache
from .compiler import CompiledSystem, TraceError, compile_system, structure_of
from .pcsystem import compiled_system
from .runner import Runner
from .simulator import INTEGRATORS, Simulator, get_simulator

__all__ = ["CompiledSystem", "INTEGRATORS", "Runner", "Simulator", "TraceError", "c_compiler",
           "cache_dir", "clear_cache", "compile_system", "compiled_system", "get_simulator",
           "structure_of"]
