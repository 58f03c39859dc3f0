"""The one batch driver: many runs in chunks, on threads, worker processes or Dask.

Sweeps, robustness studies, tuning's populations, ``reproduce``'s runs and the
bifurcation grid all go through :func:`run_batch`:

* **chunks** -- a task is a list of ``(key, item)`` pairs, run by one call of the
  study's ``work(shared, items, threads)`` (a module-level function, so that it pickles)
  which returns ``[(key, result), ...]``; ``shared`` (the compiled runners, say) is sent
  to each worker once;
* **where** -- in this process (``parallel="threads"``: ``work`` gets the threads),
  on worker processes (forked where the platform can, else spawned), or on a Dask
  cluster (:func:`executor_of` says which; :func:`local_mode` how a local study
  uses the cores);
* **a lost worker** -- a worker process that dies (killed by the kernel's OOM killer,
  a crash in compiled code) is the driver's business: the chunks it was running are run
  again, one at a time, in a fresh worker; a chunk that kills its worker a second time
  is run point by point, and a point that kills its worker then is given to
  ``lost(key, reason)`` (a study records it as ``failed``, "worker died: signal 9")
  while the batch goes on.  On Dask, the scheduler reschedules a lost worker's tasks
  itself (``distributed.scheduler.allowed-failures``, default 3 -- then its
  ``KilledWorker`` error); each task is also resubmitted ``retries`` times
  (``client.submit(..., retries=...)``);
* **keeping** -- each finished chunk goes to the ``store`` at once
  (:mod:`.store`: a study's table and ``metadata.json``), so an interrupted batch keeps
  every finished point and a resumed one skips them; a store that cannot be written
  (a full disk) stops the batch with :class:`~supercav_ctrl.model.errors.OutputError`,
  one line naming the file, the points kept and ``--resume``;
* **progress** -- a tqdm bar of points done and their rate.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
from collections.abc import Mapping

from ..model.errors import InputError, OutputError, check_choice, check_number

__all__ = ["run_batch", "local_mode", "executor_of", "PARALLEL_MODES", "PROCESS_POINTS",
           "EXECUTORS", "DASK_RETRIES"]

#: Where a batch runs: this machine, or a Dask cluster.
EXECUTORS = ("local", "dask")

#: How ``executor="local"`` uses the cores: ``"auto"`` (worker processes for a study of
#: at least :data:`PROCESS_POINTS` points where the platform forks, else threads), or either.
PARALLEL_MODES = ("auto", "threads", "processes")

#: From how many points ``parallel="auto"`` runs worker processes instead of casadi's
#: threads.  Measured (``python benchmarks/run.py``, AFOSMC 10-s step, 2 cores, each sweep
#: compiling its own simulator): 1,000 points 1.14x faster interpreted, 1.23x compiled to
#: C, 1.34x loaded compiled from the disk cache -- casadi's threaded map shares one
#: function's memory between the threads, two processes do not; equal at 100 points;
#: slower at 10 (starting the workers costs more than it saves).
PROCESS_POINTS = 100

#: How many times a Dask task is resubmitted after an error before the batch stops.
DASK_RETRIES = 2


def executor_of(executor: str, parallel: str, scheduler: str | None, jobs) -> int:
    """Check where a batch runs; the number of jobs (default: all cores)."""
    check_choice("executor", executor, EXECUTORS)
    check_choice("parallel", parallel, PARALLEL_MODES)
    if scheduler is not None and executor != "dask":
        raise InputError("a scheduler address needs executor='dask'")
    return check_number("jobs", int(jobs) if jobs is not None else (os.cpu_count() or 1), 1,
                        integer=True)


def local_mode(parallel: str, executor: str, jobs: int, points: int,
               chunk: int | None = None) -> tuple[str | None, int]:
    """How a study of ``points`` runs on ``jobs`` cores: ``(parallel, chunk)``.

    ``parallel`` resolved (``"auto"``: processes from :data:`PROCESS_POINTS`
    points where the platform can fork, else threads; ``None`` for Dask) and
    the points per task (default: 4 per thread, so that one casadi call keeps
    every thread busy; 16 per process or Dask task, fewer round trips yet
    small enough to balance and to keep on resume).  A bad mode raises
    :class:`InputError` naming the valid ones.
    """
    executor_of(executor, parallel, None, jobs)
    if executor != "local":
        mode = None
    elif parallel == "auto":
        fork = "fork" in mp.get_all_start_methods()
        mode = "processes" if jobs > 1 and points >= PROCESS_POINTS and fork else "threads"
    else:
        mode = parallel
    if chunk:
        return mode, int(chunk)
    return mode, (min(64, 4 * jobs) if mode == "threads" else 16)


# ----------------------------------------------------------------------------- workers
_SHARED: list = [None]


def _init_worker(work, shared):
    _SHARED[0] = (work, shared)


def _in_worker(items):
    work, shared = _SHARED[0]
    return work(shared, items, 1)


def _death(processes) -> str:
    """Why one of a broken pool's ``processes`` died: its exit signal, read once the pool is
    shut down (the pool reaps them; a second waiter in another thread may see no status)."""
    codes = [p.exitcode for p in processes if p.exitcode not in (None, 0)]
    sig = next((-c for c in codes if c < 0), None)
    return f"worker died: signal {sig}" if sig else "worker died"


def _processes(tasks, work, shared, jobs, lost):
    """Yield each task's results from worker processes; a worker that dies costs a retry."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    # fork where there is one (no re-import of the caller's script; casadi keeps no
    # threads between calls), else spawn.
    context = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")

    def pool_of(n):
        return ProcessPoolExecutor(max_workers=n, mp_context=context,
                                   initializer=_init_worker, initargs=(work, shared))

    def alone(items):  # in a fresh worker of its own: None if it died, with why
        with pool_of(1) as pool:
            fut = pool.submit(_in_worker, items)
            workers = list(pool._processes.values())  # started by submit
            with contextlib.suppress(BrokenProcessPool):
                return fut.result(), None
        return None, _death(workers)

    todo, suspects = list(tasks), []
    while todo:  # at most `jobs` tasks in flight: a broken pool's are the suspects
        pool, running = pool_of(jobs), {}
        try:
            while todo or running:
                while todo and len(running) < jobs:
                    items = todo.pop(0)
                    running[pool.submit(_in_worker, items)] = items
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in finished:
                    chunk = fut.result()  # BrokenProcessPool if a worker died
                    del running[fut]
                    yield chunk
        except BrokenProcessPool:
            suspects += running.values()
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    for items in suspects:
        chunk, _why = alone(items)
        if chunk is not None:
            yield chunk
            continue
        for item in items:  # it killed its worker a second time: point by point
            chunk, why = alone([item])
            yield chunk if chunk is not None else [(item[0], lost(item[0], why))]


def _dask(tasks, work, shared, jobs, scheduler):
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError("executor='dask' needs Dask: pip install \"supercav_ctrl[dask]\"") \
            from None
    cluster = None
    if scheduler is None:
        import logging

        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout=30)
    try:
        [remote] = client.scatter([shared], broadcast=True)
        futures = [client.submit(work, remote, items, 1, pure=False, retries=DASK_RETRIES)
                   for items in tasks]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _results(tasks, work, shared, executor, parallel, jobs, scheduler, lost):
    if executor == "dask":
        return _dask(tasks, work, shared, jobs, scheduler)
    if parallel == "processes" and len(tasks) > 1:
        return _processes(tasks, work, shared, jobs, lost)
    return (work(shared, items, jobs) for items in tasks)


# ----------------------------------------------------------------------------- driver
def run_batch(tasks, work, shared=None, *, executor: str = "local", parallel: str = "threads",
              jobs: int = 1, scheduler: str | None = None, store=None, lost=None,
              progress: str | None = None, finished: int = 0, total: int | None = None,
              callback=None, meta: Mapping | None = None) -> dict:
    """Run ``tasks`` with ``work``; ``{key: result}`` of every item.

    Parameters
    ----------
    tasks : list of lists of ``(key, item)``
        The chunks (each one call of ``work``).
    work : callable ``work(shared, items, threads) -> [(key, result), ...]``
        A module-level function (it travels to worker processes and Dask by name).
    shared : object, optional
        What every call of ``work`` gets (sent to each worker once).
    executor, parallel, jobs, scheduler
        Where the chunks run (:func:`local_mode`; ``parallel="threads"`` runs them
        here, ``work`` getting ``jobs`` threads).
    store : object, optional
        Where finished chunks go (:class:`~.store.TableStore` or :class:`~.store.RunStore`):
        ``store.append([(key, result), ...])`` after each chunk, and, if the batch
        stops, ``store.interrupted(finished, **meta)``.
    lost : callable ``lost(key, reason) -> result``, optional
        The result of an item whose worker died twice (default: the batch stops).
    progress : str, optional
        The description of a progress bar (None: no bar).
    finished, total
        Points done before (a resumed batch) and the batch's size, for the bar.
    callback : callable ``callback(done, total)``, optional
        After every chunk (raise to stop).
    meta : mapping, optional
        What ``store.interrupted`` records.

    Raises
    ------
    OutputError
        If the store cannot be written (a full disk): the message names the file, the
        points kept and how to go on.
    """
    n_todo = sum(len(items) for items in tasks)
    total = total if total is not None else finished + n_todo
    results: dict = {}
    from tqdm.auto import tqdm

    bar = tqdm(total=total, initial=finished, unit="sim", desc=progress, smoothing=0.1,
               disable=not (progress and n_todo))

    def no_loss(key, reason):
        raise RuntimeError(f"{reason} running {key!r}")

    done = finished
    try:
        for chunk in _results(tasks, work, shared, executor, parallel, jobs, scheduler,
                              lost or no_loss):
            results.update(chunk)
            if store is not None:
                try:
                    store.append(chunk)
                except OSError as exc:
                    raise OutputError(f"cannot write {getattr(store, 'path', 'the output')}: "
                                      f"{exc.strerror or exc}; {done} points are saved -- free "
                                      f"space and run the same command with --resume to go "
                                      f"on") from None
            done += len(chunk)
            bar.update(len(chunk))
            if callback is not None:
                callback(done, total)
    except BaseException:
        if store is not None:
            store.interrupted(done, **dict(meta or {}))
        raise
    finally:
        bar.close()
    return results
