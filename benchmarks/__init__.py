"""Benchmarks and experiment scripts of teacher_student_env (run from the repository root with
``python -m benchmarks.<name>``); results are recorded in ``benchmarks/RESULTS.md``."""
