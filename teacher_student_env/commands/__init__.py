"""Subcommands of ``tse`` (see :mod:`teacher_student_env.cli` for the module protocol)."""
