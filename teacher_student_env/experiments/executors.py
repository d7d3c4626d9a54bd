"""Executors: where runs execute. Inline (this process), local (a process pool), Ray.

Every executor calls the same :func:`~teacher_student_env.experiments.runner.execute_run` per
run, which takes the run's lock, skips a finished run, resumes a partial one and writes the
checked result into the shared output directory; executors only differ in where that call
happens. Each yields one :class:`Outcome` per run as runs finish.

* ``inline``: in the calling process, one run after another (tests, debugging, a teacher
  registered only in this process).
* ``local`` (default): a ``spawn`` process pool with ``workers`` processes (default: the
  number of cores), one run per worker at a time; each worker is pinned to one BLAS/OpenMP
  thread: ``OMP_NUM_THREADS`` & co. are set to 1 in the environment the workers are spawned
  with (so before numpy or torch are imported there), the worker's initializer applies
  ``threadpoolctl.threadpool_limits(1)``, and student runs call ``torch.set_num_threads(1)``.
  Workers die with the driver: if ``tse bench`` is killed (SIGKILL, SIGTERM), each worker
  notices within :data:`PARENT_POLL_S` seconds (at once on Linux) and exits, and the pool's
  resource tracker follows; the interrupted runs resume at the next ``tse bench``.
* ``ray``: see :mod:`teacher_student_env.experiments.ray_executor`.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from typing import Any

from ..checks import check_int
from .outcome import THREAD_ENV_VARS, Outcome, pinned_thread_env
from .spec import BenchRun

__all__ = [
    "EXECUTORS",
    "THREAD_ENV_VARS",
    "InlineExecutor",
    "LocalExecutor",
    "Outcome",
    "make_executor",
    "pinned_thread_env",
]

EXECUTORS = ("inline", "local", "ray")


#: Seconds between two checks, in a pool worker, that its driver is still alive.
PARENT_POLL_S = 0.5


def _die_with_parent(parent_pid: int, use_pdeathsig: bool) -> None:
    """Make this pool worker exit when the driver ``parent_pid`` dies (even by SIGKILL).

    Two guards: on Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (instant; only when the driver
    spawned the pool from its main thread, since the signal fires when the spawning *thread*
    ends), and everywhere a daemon thread that polls ``os.getppid()`` every
    :data:`PARENT_POLL_S` seconds and exits the process once the driver is gone (re-parented
    workers get another parent pid). The pool's resource tracker then sees its last writer
    gone and exits too.
    """
    if use_pdeathsig and sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # no libc prctl: the poller below still works
            pass
    if os.getppid() != parent_pid:  # the driver died before we got here
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="tse-parent-watch", daemon=True).start()


def _worker_init(imports: Sequence[str], parent_pid: int | None = None,
                 use_pdeathsig: bool = False) -> None:
    """Initializer of a pool worker: dies with its driver, one BLAS thread, the user's
    modules imported."""
    if parent_pid is not None:
        _die_with_parent(parent_pid, use_pdeathsig)
    for k in THREAD_ENV_VARS:
        os.environ[k] = "1"
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)
    from .runner import import_user_modules

    import_user_modules(imports)


def check_workers(workers: Any) -> int | None:
    """``workers``: None (the executor's default) or an int >= 1; TypeError for ``True`` or
    ``2.0``, ValueError for ``0`` or ``-3``."""
    if workers is None:
        return None
    return check_int("workers", workers, 1)


class InlineExecutor:
    """Runs in this process, one after another."""

    name = "inline"

    def __init__(self, workers: int | None = None) -> None:
        # one run at a time whatever ``workers`` says, but a bad value is refused as by the
        # other executors (never silently ignored)
        check_workers(workers)
        self.workers = 1

    def run(
        self, specs: Sequence[BenchRun], out_dir: str, imports: Sequence[str] = ()
    ) -> Iterator[Outcome]:
        from .runner import execute_run, import_user_modules

        import_user_modules(imports)
        for spec in specs:
            yield Outcome(**execute_run(spec.to_dict(), str(out_dir), list(imports)))


class LocalExecutor:
    """A ``spawn`` process pool of ``workers`` processes (default: ``os.cpu_count()``).

    Student runs (deep RL: torch, physics worlds, replay buffers) each get a fresh worker
    process (``max_tasks_per_child=1``): what one run leaves allocated cannot pile up over the
    runs a worker plays (a Stump Tracks PPO study's workers held 10-12 GB after five runs
    each) nor leak into the next run. Toy runs, a second or less each, share their workers."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        n = check_workers(workers)
        self.workers = n if n is not None else (os.cpu_count() or 1)

    def run(
        self, specs: Sequence[BenchRun], out_dir: str, imports: Sequence[str] = ()
    ) -> Iterator[Outcome]:
        from .runner import execute_run

        if not specs:
            return
        ctx = mp.get_context("spawn")
        n = min(self.workers, len(specs))
        # workers die with this process (see _die_with_parent); prctl's death signal is tied
        # to the spawning thread, so it is used only when the pool is made by the main thread
        # (workers are spawned by the thread that submits, this one)
        main = threading.current_thread() is threading.main_thread()
        with pinned_thread_env(1):
            pool = cf.ProcessPoolExecutor(
                max_workers=n, mp_context=ctx, initializer=_worker_init,
                initargs=(list(imports), os.getpid(), main),
                max_tasks_per_child=fresh_worker_per_run(specs),
            )
        with pool:
            # the thread variables stay set while workers may still be spawned (on demand)
            with pinned_thread_env(1):
                futures = {
                    pool.submit(execute_run, s.to_dict(), str(out_dir), list(imports)): s
                    for s in specs
                }
            start = time.time()
            for fut in cf.as_completed(futures):
                spec = futures[fut]
                try:
                    yield Outcome(**fut.result())
                except Exception as exc:  # noqa: BLE001 - a worker died (killed, out of memory)
                    yield Outcome(
                        spec.run_id, "failed", f"{type(exc).__name__}: {exc}", time.time() - start
                    )


def fresh_worker_per_run(specs: Sequence[BenchRun]) -> int | None:
    """``1`` (a new worker process for every run) when any run is a student run, else None
    (workers play many runs)."""
    return 1 if any(s.kind == "student" for s in specs) else None


def make_executor(name: str = "local", *, workers: int | None = None, address: str | None = None):
    """An executor by name: ``"inline"``, ``"local"`` or ``"ray"`` (``address``: a Ray
    cluster's address, e.g. ``"auto"`` or ``"ray://head:10001"``; None starts a local Ray)."""
    if name == "inline":
        return InlineExecutor(workers)
    if name == "local":
        return LocalExecutor(workers)
    if name == "ray":
        from .ray_executor import RayExecutor

        return RayExecutor(workers=workers, address=address)
    raise ValueError(f"executor must be one of {EXECUTORS}; got {name!r}")
