"""A latest-wins scheduler: slider moves that come faster than runs finish do not queue up.

In a notebook, widget callbacks arrive on the kernel's thread, one message at a time: a
callback that simulated there would hold every later move in the kernel's queue and run
them all, one after the other.  :class:`LatestWins` instead keeps one pending value --
each submit replaces it -- and one worker thread that runs the pending value whenever
the last run has finished, so the callback returns at once and only the newest values
run.
"""

from __future__ import annotations

import threading

__all__ = ["LatestWins"]


class LatestWins:
    """Run ``work(values)`` for the newest values submitted, one run at a time.

    Parameters
    ----------
    work : callable
        Called with the values of a :meth:`submit`; it should not raise (an exception
        ends the drain and is re-raised by an inline :meth:`submit`).
    threaded : bool
        Run on a worker thread (the notebook's case; :meth:`submit` returns at once), or
        inline in the caller of :meth:`submit` (deterministic: a submit made while a run
        is in progress, e.g. from within ``work``, only replaces the pending values).
    """

    def __init__(self, work, threaded: bool = True):
        self.work, self.threaded = work, threaded
        self.ran = []  #: the values run, in order
        self._pending = None
        self._lock = threading.Lock()
        self._idle = threading.Event()
        self._idle.set()

    def submit(self, values) -> None:
        """Make ``values`` the next to run (replacing any not yet started); start a run if
        none is in progress."""
        with self._lock:
            self._pending = values
            if not self._idle.is_set():
                return  # the run in progress picks them up when it finishes
            self._idle.clear()
        if self.threaded:
            threading.Thread(target=self._drain, daemon=True, name="explore").start()
        else:
            self._drain()

    def _drain(self) -> None:
        while True:
            with self._lock:
                values, self._pending = self._pending, None
                if values is None:
                    self._idle.set()
                    return
            self.ran.append(values)
            try:
                self.work(values)
            except BaseException:
                with self._lock:
                    self._pending = None
                    self._idle.set()
                raise

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until no run is in progress or pending; False if ``timeout`` [s] passed."""
        return self._idle.wait(timeout)
