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
"""

from ..engine.cache import c_compiler
from ..model.deprecation import warn
from .codegen import (
    MAX_SAMPLE_TIME,
    STRICT_FLAGS,
    ExportedController,
    check_export_sample_time,
    check_out_dir,
    export_c,
)
from .harness import (
    Agreement,
    CController,
    CompileError,
    c_system,
    compile_library,
    replay,
    verify,
)


def find_compiler() -> str | None:
    """Deprecated (0.3): :func:`supercav_ctrl.engine.c_compiler`, the one C-compiler lookup."""
    warn("supercav_ctrl.export.find_compiler()", "supercav_ctrl.engine.c_compiler()")
    return c_compiler()


__all__ = ["Agreement", "CController", "CompileError", "ExportedController", "MAX_SAMPLE_TIME",
           "STRICT_FLAGS", "c_system", "check_export_sample_time", "check_out_dir",
           "compile_library", "export_c", "find_compiler", "replay", "verify"]
