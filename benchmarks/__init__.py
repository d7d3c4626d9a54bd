"""Benchmarks and experiment scripts of teacher_student_env, **from a clone of the repository
only** (not in the wheel; run from the repository root with ``python -m benchmarks.<name>``);
results are recorded in ``benchmarks/RESULTS.md``. The installed equivalents of the studies
are ``tse bench`` and ``tse plot``."""
