"""The digital controller as verified, dependency-free C (``docs/export.md``).

* :func:`export_c` -- C99 source, header and README of a controller at a sample time:
  casadi code generation of the compiled digital controller, ``NAME_init`` and
  ``NAME_step``, the parameters as a struct (:mod:`.codegen`; the text of the files:
  :mod:`.text`);
* :func:`compile_library`, :class:`CController` -- the export compiled with the
  system's C compiler and loaded with ``ctypes``; :func:`c_system` -- the C controller
  as a python-control system, which ``closed_loop`` and ``run`` fly like any other;
  :func:`replay`, :func:`verify` -- the C controller against the Python digital
  controller, open loop and in closed loop with the plant (:mod:`.harness`).

The package's names are those of :mod:`.codegen` and :mod:`.harness` (their ``__all__``)
and the deprecated :func:`find_compiler`.
"""

from ..engine.cache import c_compiler
from ..model.deprecation import warn
from . import codegen, harness
from .codegen import *  # noqa: F403 (their __all__, below)
from .harness import *  # noqa: F403


def find_compiler() -> str | None:
    """Deprecated (0.3): :func:`supercav_ctrl.engine.c_compiler`, the one C-compiler lookup."""
    warn("supercav_ctrl.export.find_compiler()", "supercav_ctrl.engine.c_compiler()")
    return c_compiler()


__all__ = [*codegen.__all__, *harness.__all__, "find_compiler"]
