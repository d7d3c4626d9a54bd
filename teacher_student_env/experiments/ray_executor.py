"""The Ray executor (extra ``ray``): each run is one Ray task on a cluster or a local Ray.

Runs are ``ray.remote(num_cpus=1)`` tasks calling the same
:func:`~teacher_student_env.experiments.runner.execute_run` as the local pool: the result
files are written into the output directory, which must be shared by every node (NFS or
similar); the driver then re-reads and checks them (it never trusts a task's return value
alone). Each task runs with one BLAS/OpenMP thread (``runtime_env`` environment variables).
``address=None`` starts a private local Ray (``num_cpus=workers``, no dashboard) and shuts
it down afterwards; an address (``"auto"``, ``"ray://head:10001"``) joins a running cluster,
which is left running. No cluster code of our own: Ray schedules and retries nothing but our
function calls.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from .outcome import THREAD_ENV_VARS, Outcome
from .spec import BenchRun

__all__ = ["RayExecutor"]


def _import_ray():
    try:
        import ray
    except ImportError:  # pragma: no cover - depends on the installation
        raise ImportError(
            "the Ray executor needs ray: pip install 'teacher-student-env[ray]'"
        ) from None
    return ray


def _ray_task(spec: dict, out_dir: str, imports: list, paths: list) -> dict:
    """Body of the Ray task (runs on a worker node)."""
    import sys

    for p in paths:  # the driver's source checkout, so that workers import the same code
        if p not in sys.path:
            sys.path.insert(0, p)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)
    from teacher_student_env.experiments.runner import execute_run, import_user_modules

    import_user_modules(imports)
    return execute_run(spec, out_dir, imports)


class RayExecutor:
    """Run each run as a Ray task (see the module docstring)."""

    name = "ray"

    def __init__(
        self,
        workers: int | None = None,
        address: str | None = None,
        init_kwargs: dict | None = None,
    ) -> None:
        from ..checks import check_int

        # None (Ray's CPUs) or an int >= 1: TypeError for True or 2.0, ValueError for 0 or -3
        self.workers = None if workers is None else check_int("workers", workers, 1)
        self.address = address
        #: extra keyword arguments of ``ray.init`` (e.g. ``_temp_dir``)
        self.init_kwargs = dict(init_kwargs or {})

    def run(
        self, specs: Sequence[BenchRun], out_dir: str, imports: Sequence[str] = ()
    ) -> Iterator[Outcome]:
        ray = _import_ray()
        if not specs:
            return
        started_here = False
        if not ray.is_initialized():
            env = {k: "1" for k in THREAD_ENV_VARS}
            kwargs: dict = {"runtime_env": {"env_vars": env}, "log_to_driver": False}
            if self.address is None:
                kwargs.update(
                    num_cpus=self.workers or (os.cpu_count() or 1), include_dashboard=False
                )
            else:
                kwargs["address"] = self.address
            ray.init(**{**kwargs, **self.init_kwargs})
            started_here = True
        try:
            root = str(Path(__file__).resolve().parents[2])
            paths = [root, os.getcwd()]
            task = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
            refs = {
                task.remote(s.to_dict(), os.path.abspath(out_dir), list(imports), paths): s
                for s in specs
            }
            pending = list(refs)
            start = time.time()
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    spec = refs[ref]
                    try:
                        yield Outcome(**ray.get(ref))
                    except Exception as exc:  # noqa: BLE001 - the task or its worker died
                        yield Outcome(
                            spec.run_id,
                            "failed",
                            f"{type(exc).__name__}: {exc}",
                            time.time() - start,
                        )
        finally:
            if started_here:
                ray.shutdown()
