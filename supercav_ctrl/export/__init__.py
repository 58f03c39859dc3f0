"""The digital controller as verified, dependency-free C (``docs/export.md``).

* :func:`export_c` -- C99 source, header and README of a controller at a sample time:
  casadi code generation of the compiled digital controller, ``NAME_init`` and
  ``NAME_step``, the parameters as a struct (:mod:`.codegen`; the text of the files:
  :mod:`.text`);
* :func:`compile_library`, :class:`CController` -- the export compiled with the
  system's C compiler and loaded with ``ctypes``; :func:`replay`, :func:`simulate_c`,
  :func:`run_c`, :func:`verify` -- the C controller against the Python digital
  controller, open loop and in closed loop with the plant (:mod:`.harness`).
"""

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
    compile_library,
    find_compiler,
    replay,
    run_c,
    simulate_c,
    timing_program,
    verify,
)

__all__ = ["Agreement", "CController", "CompileError", "ExportedController", "MAX_SAMPLE_TIME",
           "STRICT_FLAGS", "check_export_sample_time", "check_out_dir", "compile_library",
           "export_c", "find_compiler", "replay", "run_c", "simulate_c", "timing_program",
           "verify"]
