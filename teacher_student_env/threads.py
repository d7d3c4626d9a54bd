"""Thread limits for numerical work on small shared machines.

scikit-learn's mixture fits and torch updates get many times slower when their thread pools
oversubscribe two shared cores. Library code wraps every fit or update in
:func:`single_threaded` (BLAS/OpenMP pools limited to one thread for the duration).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["single_threaded"]


@contextlib.contextmanager
def single_threaded(limit: int = 1) -> Iterator[None]:
    """Limit BLAS and OpenMP thread pools to ``limit`` threads inside the ``with`` block."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=limit):
        yield
