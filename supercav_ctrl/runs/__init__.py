"""Runs of a closed loop: one run contract for every back end, the metrics, many runs at once.

* :mod:`.backends` -- the run contract (:class:`~.backends.Backend`: a loop, a scenario
  and numerics in; a response with its numerics record, or the verdict, out) and its
  back ends: python-control, the loop compiled into one python-control system, the
  casadi engine;
* :mod:`.simulation` -- :func:`simulate` (a back end by name) and :func:`run` (every
  metric, with the undisturbed twin a disturbance needs; never raises for a lost run);
* :mod:`.metrics` -- the performance criteria, from a recorded trajectory;
* :mod:`.batch` -- the one batch driver: chunks, resume, threads, processes or Dask,
  retries of a lost worker, progress, metadata;
* :mod:`.files`, :mod:`.columns` -- metadata, CSV and JSON; what every column means.
"""
