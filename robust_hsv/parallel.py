"""Independent work through any ``concurrent.futures.Executor``: in process by default, a process pool, or Dask.

Everything here that runs over many members, samples or designs takes ``executor=``: anything with the
``concurrent.futures.Executor`` interface (``submit`` / ``map``), so

* ``None`` (the default) runs in this process, one item after the other;
* ``concurrent.futures.ProcessPoolExecutor(2)`` uses the other core (or :func:`process_pool`);
* ``dask.distributed.Client(address).get_executor()`` sends the work to a Dask cluster (the optional extra
  ``robust_hsv[dask]``); a ``LocalCluster`` works the same way.

The work items are top-level functions of picklable arguments (arrays, dataclasses, ``control.StateSpace``),
so they travel to other processes and machines. Results come back in the order of the items, whatever order
they finish in, so a seeded sweep gives the same answer on any executor.

The heavy in-process work -- a design's synthesis and its validation -- runs within :func:`one_blas_thread`:
its matrices are at most about 40 x 40, where BLAS threads only cost (7x on a busy 2-core machine).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os

from robust_hsv.errors import InputError
from threadpoolctl import threadpool_limits
import control as ct
import copyreg
import multiprocessing
import pickle
import threading
import time

__all__ = [
    "side_by_side",
    "InProcessExecutor",
    "run_map",
    "chunks",
    "free_cores",
    "process_pool",
    "check_executor",
    "stop_pool",
    "one_blas_thread",
]


class InProcessExecutor(cf.Executor):
    """An executor that runs each call at once, in this process (the default everywhere)."""

    def submit(self, fn, /, *args, **kwargs):
        f = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # the caller sees it through f.result(), as with any executor
            f.set_exception(exc)
        return f


def check_executor(executor):
    """``executor`` itself, or an :class:`InProcessExecutor` for None; TypeError naming what was given otherwise."""
    if executor is None:
        return InProcessExecutor()
    if not callable(getattr(executor, "submit", None)):
        raise TypeError(
            f"executor must be a concurrent.futures.Executor (something with submit()), e.g. "
            f"ProcessPoolExecutor() or a dask Client's get_executor(); got {type(executor).__name__}"
        )
    return executor


def run_map(fn, items, *, executor=None) -> list:
    """``[fn(item) for item in items]`` through ``executor``; results in the order of ``items``.

    The first exception raised by any call propagates (after the others are cancelled where possible).
    """
    ex = check_executor(executor)
    futures = [ex.submit(fn, item) for item in items]
    try:
        return [f.result() for f in futures]
    except BaseException:
        for f in futures:
            f.cancel()
        raise


def side_by_side(fn, items, *, executor=None) -> list:
    """``[fn(item) for item in items]``, the first here and the others through ``executor`` at the same time.

    For a few long, independent calls where this process would otherwise wait: a pool's worker starts up
    (spawn: about 2 s of imports) while this process already computes the first. Without an executor (or with
    one item), one after another here. Results in the order of ``items``; the first exception propagates,
    after the calls not yet started are cancelled.
    """
    items = list(items)
    if executor is None or len(items) < 2:
        return [fn(x) for x in items]
    ex = check_executor(executor)
    rest = []
    try:
        rest.extend(ex.submit(fn, x) for x in items[1:])
        return [fn(items[0])] + [f.result() for f in rest]
    except BaseException:
        for f in rest:
            f.cancel()
        raise


def chunks(n: int, size: int) -> list:
    """``[(start, stop), ...]`` covering ``range(n)`` in pieces of at most ``size``."""
    if not isinstance(n, int) or n < 0 or not isinstance(size, int) or size < 1:
        raise InputError(f"chunks needs n >= 0 and size >= 1 (integers), got {n!r}, {size!r}")
    return [(i, min(i + size, n)) for i in range(0, n, size)]


def free_cores() -> int:
    """Cores this process may use (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def process_pool(max_workers: int | None = None, *, min_workers: int = 2):
    """A process pool of ``max_workers`` (default: the free cores), or None when fewer than ``min_workers``
    (a pool of one worker is worth it only beside work of this process's own: ``min_workers=1``).

    The workers are started with 'spawn' (no copy of this process's threads and locks; matplotlib and BLAS
    are safe in them), which costs about a second of start-up: worth it for work of several seconds.
    """
    n = free_cores() if max_workers is None else int(max_workers)
    if n < max(1, min_workers):
        return None
    return cf.ProcessPoolExecutor(
        max_workers=n,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_worker_start,
        initargs=(os.getpid(),),
    )


def _worker_start(parent_pid: int):
    """A pool worker's start: one BLAS thread for good (its work is small dense matrices, and the pool already
    has a worker per core; whatever the environment it was started from), and the watch on its parent."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    _watch_parent(parent_pid)


def _watch_parent(parent_pid: int, period_s: float = 0.5):
    """In a worker: end this process when its parent is gone (killed, even by SIGKILL, which no handler sees).

    A daemon thread polls the parent's pid; an orphan is re-parented, so its parent pid changes.
    """

    def watch():
        while True:
            time.sleep(period_s)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="robust-hsv-parent-watch").start()


def stop_pool(pool) -> None:
    """Stop a process pool now: pending work cancelled, running workers terminated (an interrupted run).

    ``shutdown`` alone would wait for the running designs to finish; Python 3.14 has
    ``terminate_workers()``, older versions keep the worker processes in ``_processes``.
    """
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(5)


# ----------------------------------------------------------------------------- BLAS threads in this process

_blas_lock = threading.Lock()
_blas_owner = None  # the thread whose outermost one_blas_thread block holds the limit (None: no block open)


@contextlib.contextmanager
def one_blas_thread():
    """Within the block, this process's BLAS libraries (OpenBLAS, MKL, ...) use one thread each.

    Every in-process entry point of the heavy work -- :func:`robust_hsv.validation.validate`,
    :func:`robust_hsv.synthesis.registry.synthesize`, the ``design_*`` designers, and the robust analysis a
    notebook calls directly (:func:`~robust_hsv.analysis.robust_margin.robust_margin`,
    :func:`~robust_hsv.analysis.mu.mu_lower_margin`, :func:`~robust_hsv.analysis.branch_bound.prove_box`)
    -- runs within it. Their
    matrices are at most about 40 x 40: there BLAS threads only cost, and on a busy machine they cost 7x
    (measured: one design's validation took 112.6 s with OpenBLAS's default threads and 9.9 s with one, with
    two other processes on the 2 cores). One thread is also one summation order, whatever the machine's cores.

    The caller's own settings (``threadpoolctl.threadpool_limits``, the ``*_NUM_THREADS`` variables) are
    restored when the block ends. The limit is process-wide (OpenBLAS with pthreads has one pool per process),
    so one thread owns it: the first to open a block sets it, and restores the settings when its outermost
    block ends. Blocks nested in it, and blocks opened meanwhile in other threads, change nothing -- the
    behaviour of threadpoolctl 3.8, kept on older versions too, where a block in a second thread would save
    the limit of the first as "the caller's" and leave it behind. Worker processes get one thread from their
    start instead (their environment; see :class:`robust_hsv.reporting.runs.single_threaded_blas`).

    Returns
    -------
    context manager
        Also usable as a decorator: ``@one_blas_thread()``.

    Examples
    --------
    >>> from threadpoolctl import threadpool_info
    >>> with one_blas_thread():
    ...     print({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})
    {1}
    """
    global _blas_owner
    me = threading.current_thread()
    with _blas_lock:
        owner = _blas_owner is None
        if owner:
            _blas_owner = me
    if not owner:  # nested, or another thread's block holds the limit
        yield
        return
    try:
        with threadpool_limits(1, user_api="blas"):
            yield
    finally:
        with _blas_lock:
            _blas_owner = None


# ----------------------------------------------------------------------------- pickling control.StateSpace


def _rebuild_statespace(A, B, C, D, dt, states, inputs, outputs, name):
    return ct.ss(A, B, C, D, dt, states=states, inputs=inputs, outputs=outputs, name=name)


def _reduce_statespace(sys):
    return _rebuild_statespace, (
        sys.A,
        sys.B,
        sys.C,
        sys.D,
        sys.dt,
        list(sys.state_labels),
        list(sys.input_labels),
        list(sys.output_labels),
        sys.name,
    )


def register_statespace_pickling() -> bool:
    """Teach pickle to send a ``control.StateSpace`` (matrices, dt and signal names) to another process.

    python-control 0.10.1-0.10.2 keeps two lambdas on every StateSpace, so pickle refuses it
    (python-control issue #1162). Registered only where pickling fails; returns whether it was needed.
    """
    try:
        pickle.dumps(ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))
        return False
    except (AttributeError, pickle.PicklingError, TypeError):
        copyreg.pickle(ct.StateSpace, _reduce_statespace)
        return True


register_statespace_pickling()
