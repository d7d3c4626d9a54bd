"""A fork server for the kill tests of ``tests/test_faults.py`` (``tse train`` killed at
random moments, or at every file-system operation of a run).

Started once (``python tests/_fork_server.py``), it imports the library, prints ``ready``,
then reads one JSON command a line on stdin: ``{"argv": [...], "die_at": k or null}``. For
each it forks a child that runs ``tse`` (``cli.main(argv)``, its output sent to
``/dev/null``) and prints the child's pid; when the child ends it prints its exit code
(negative: the signal that killed it). With ``die_at = k`` the child's k-th call of
``os.open``, ``os.replace``, ``os.rename``, ``os.mkdir``, ``os.unlink`` or ``os.rmdir`` ends
it at once (``os._exit(17)``, before the call does anything): what a SIGKILL at that point
leaves on disk. With ``"trace": path`` the child writes every such call (``k name path``)
to ``path`` when it ends. Forking from this fresh, single-threaded interpreter is cheap (no imports per
run) and safe (no threads of a test session are copied).
"""

from __future__ import annotations

import json
import os
import sys

DIE_CODE = 17
OPS = ("open", "replace", "rename", "mkdir", "unlink", "rmdir")


def _die_at(k: int, trace: str | None) -> None:
    count = [0]
    log = [] if trace else None

    def wrap(fn):
        def inner(*args, **kwargs):
            count[0] += 1
            if count[0] == k:
                os._exit(DIE_CODE)
            if log is not None:
                log.append(f"{count[0]} {fn.__name__} {args[0]!s}")
            return fn(*args, **kwargs)
        return inner

    if trace:
        import atexit

        def save() -> None:
            with open(trace, "w") as fh:  # (builtins.open: not counted)
                fh.write("\n".join(log) + "\n")
        atexit.register(save)

    for name in OPS:
        setattr(os, name, wrap(getattr(os, name)))


def _child(cmd: dict) -> int:
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    from teacher_student_env.cli import main

    if cmd.get("die_at") or cmd.get("trace"):
        _die_at(int(cmd.get("die_at") or 0), cmd.get("trace"))
    code = int(main(cmd["argv"]))
    if cmd.get("trace"):
        import atexit

        atexit._run_exitfuncs()
    return code


def serve() -> None:
    from teacher_student_env.commands import train  # noqa: F401 (warm the imports)
    from teacher_student_env.run import RunSpec, build_run

    build_run(RunSpec(env="toy", teacher="random", total_steps=10))
    print("ready", flush=True)
    for line in sys.stdin:
        cmd = json.loads(line)
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                code = _child(cmd)
            except BaseException:  # noqa: BLE001 (a child reports by its exit code only)
                code = 1
            finally:
                os._exit(code)
        print(pid, flush=True)
        _, status = os.waitpid(pid, 0)
        print(os.waitstatus_to_exitcode(status), flush=True)


if __name__ == "__main__":
    serve()
