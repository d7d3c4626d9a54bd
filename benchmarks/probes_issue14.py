"""Probes of issue 14 (not a test module: run it as a script against a checkout).

    PYTHONPATH=<checkout> python benchmarks/probes_issue14.py [PROBE_ID ...]

Prints one line per probe: its id, what happened (``OK`` = the issue's expectation holds,
``BAD`` = the defect is there) and a short detail.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import baselines
from teacher_student_env.serialization import to_json
from teacher_student_env.spaces import make_task_space

RESULTS: list[tuple[str, str, str]] = []


ONLY = set(sys.argv[1:])  # probe ids to run (default: all)


def probe(pid: str):
    def deco(fn):
        if ONLY and pid not in ONLY:
            return fn
        try:
            ok, detail = fn()
        except Exception as exc:  # noqa: BLE001
            ok, detail = False, f"probe crashed: {type(exc).__name__}: {str(exc)[:120]}"
        RESULTS.append((pid, "OK" if ok else "BAD", detail))
        print(f"{pid:5s} {'OK ' if ok else 'BAD'} {fn.__doc__.strip()} -> {detail}", flush=True)
        return fn

    return deco


SPACE = make_task_space([0, 0], [1, 1])


def _raises(fn, types=(Exception,)):
    try:
        fn()
    except types as exc:
        return type(exc).__name__ + ": " + str(exc)[:100]
    return None


def _riac_trained():
    t = baselines.make("riac", SPACE, seed=0, max_region_size=20, min_region_size=2)
    rng = np.random.default_rng(0)
    for _ in range(200):
        t.update(rng.random(2), float(rng.random()))
    return t


@probe("P6a")
def _():
    """load_state_dict with n_updates=None leaves the teacher unchanged"""
    t = baselines.make("alp-gmm", SPACE, seed=0, fit_rate=20)
    for _ in range(30):
        t.update(t.sample_task(), 0.5)
    other = baselines.make("alp-gmm", SPACE, seed=1, fit_rate=20)
    before = to_json(t.state_dict())
    st = other.state_dict()
    st["n_updates"] = None
    err = _raises(lambda: t.load_state_dict(st))
    return (err is not None and to_json(t.state_dict()) == before), f"error={err!r}, unchanged={to_json(t.state_dict()) == before}"


@probe("P6b")
def _():
    """load_state_dict refuses seed='evil', n_updates=-5 and 1.7"""
    out = []
    for key, val in (("seed", "evil"), ("n_updates", -5), ("n_updates", 1.7)):
        t = baselines.make("random", SPACE, seed=0)
        st = t.state_dict()
        st[key] = val
        out.append(_raises(lambda st=st, t=t: t.load_state_dict(st)) is not None)
    return all(out), f"refused={out}"


@probe("P7")
def _():
    """RIAC refuses a state with NaN region bounds/thresholds"""
    t = _riac_trained()
    st = t.state_dict()
    alg = st["algorithm"]
    thr = np.asarray(alg["threshold"], dtype=float).copy()
    thr[:] = np.nan
    alg["threshold"] = thr
    t2 = copy.deepcopy(t)
    err = _raises(lambda: t2.load_state_dict(st))
    if err is None:
        tasks = t2.sample_tasks(1000)
        return False, f"accepted; NaN tasks in 1000: {int(np.isnan(tasks).any(axis=1).sum())}"
    return True, err


@probe("P8")
def _():
    """rng state named 'seed' does not touch the global generator"""
    np.random.seed(123)
    a = np.random.random()
    np.random.seed(123)
    t = baselines.make("random", SPACE, seed=0)
    st = t.state_dict()
    st["rng"] = dict(st["rng"], bit_generator="seed")
    err = _raises(lambda: t.load_state_dict(st))
    b = np.random.random()
    return (err is not None and a == b), f"error={err!r}; global generator untouched={a == b}"


@probe("P9a")
def _():
    """ALP-GMM with return 1e308: refused at update or keeps working"""
    t = baselines.make("alp-gmm", SPACE, seed=0, fit_rate=20)
    rng = np.random.default_rng(0)
    err = None
    for i in range(60):
        r = 1e308 if i % 2 else -1e308
        e = _raises(lambda r=r: t.update(rng.random(2), r))
        if e is not None:
            err = e
            break
    if err and "Value" in err.split(":")[0] and "episodic_return" in err:
        return True, f"refused at the door: {err}"
    try:
        json.dumps(t.state_dict(), default=lambda o: None)
        to_json(t.state_dict())
        tasks = t.sample_tasks(100)
        return bool(np.isfinite(tasks).all()), f"accepted; err during updates={err!r}"
    except Exception as exc:  # noqa: BLE001
        return False, f"accepted, then {type(exc).__name__}: {str(exc)[:80]} (err={err!r})"


@probe("P9b")
def _():
    """RL teacher with return 1e308 never proposes NaN tasks"""
    t = baselines.make("rl-teacher", SPACE, seed=0)
    err = _raises(lambda: t.update([0.5, 0.5], 1e308))
    if err:
        return True, f"refused: {err}"
    tasks = t.sample_tasks(10)
    return bool(np.isfinite(tasks).all()), f"accepted; NaN tasks={int(np.isnan(tasks).any(axis=1).sum())}"


@probe("P9c")
def _():
    """return_bounds scaling that overflows is refused"""
    err = _raises(lambda: baselines.make("alp-gmm", SPACE, return_bounds=(0.0, 1e-310)))
    if err:
        return True, f"constructor refused: {err}"
    t = baselines.make("alp-gmm", SPACE, return_bounds=(0.0, 1e-310))
    err = _raises(lambda: t.update([0.5, 0.5], 1e10))
    return err is not None, f"update error={err!r}"


@probe("P10a")
def _():
    """update(task, '1.5') and update(task, True) raise TypeError"""
    t = baselines.make("alp-gmm", SPACE, seed=0)
    e1 = _raises(lambda: t.update([0.5, 0.5], "1.5"))
    e2 = _raises(lambda: t.update([0.5, 0.5], True))
    ok = bool(e1 and e1.startswith("TypeError") and e2 and e2.startswith("TypeError"))
    return ok, f"'1.5': {e1!r}; True: {e2!r}; n_updates={t.n_updates}"


@probe("P10b")
def _():
    """update([True, False], r) and update(['0.5','0.5'], r) raise TypeError"""
    t = baselines.make("alp-gmm", SPACE, seed=0)
    e1 = _raises(lambda: t.update([True, False], 0.5))
    e2 = _raises(lambda: t.update(["0.5", "0.5"], 0.5))
    ok = bool(e1 and e1.startswith("TypeError") and e2 and e2.startswith("TypeError"))
    return ok, f"bool task: {e1!r}; str task: {e2!r}; n_updates={t.n_updates}"


@probe("P10c")
def _():
    """sample_tasks(True) raises TypeError before advancing the generator"""
    t = baselines.make("random", SPACE, seed=0)
    before = t.state_dict()["rng"]
    err = _raises(lambda: t.sample_tasks(True))
    after = t.state_dict()["rng"]
    ok = bool(err and err.startswith("TypeError") and before == after)
    return ok, f"error={err!r}; generator unchanged={before == after}"


@probe("P10d")
def _():
    """ToyStudent.run_episode of string / bool tasks raises TypeError"""
    from teacher_student_env.toy import ToyStudent

    s = ToyStudent(seed=0)
    e1 = _raises(lambda: s.run_episode(["0.5", "0.5"]))
    e2 = _raises(lambda: s.run_episode([True, False]))
    ok = bool(e1 and e1.startswith("TypeError") and e2 and e2.startswith("TypeError"))
    return ok, f"str: {e1!r}; bool: {e2!r}; episodes={s.n_episodes}"


@probe("P10e")
def _():
    """PointMassReach reset(options={'task': ['1','1']}) raises TypeError"""
    from teacher_student_env.envs.point_mass import PointMassReachEnv

    env = PointMassReachEnv()
    e1 = _raises(lambda: env.reset(options={"task": ["1", "1"]}))
    e2 = _raises(lambda: env.reset(options={"task": [True, True]}))
    ok = bool(e1 and e1.startswith("TypeError") and e2 and e2.startswith("TypeError"))
    return ok, f"str: {e1!r}; bool: {e2!r}"


def _walker():
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv

    return StumpTracksEnv()


@probe("P11a")
def _():
    """walker step() after terminated raises"""
    env = _walker()
    env.reset(seed=0, options={"task": [0.0, 6.0]})
    env.unwrapped._world.hull_contact = lambda: True  # force the fall
    _, r, term, _, _ = env.step(np.zeros(4))
    err = _raises(lambda: env.step(np.zeros(4)))
    return (term and err is not None), f"terminated={term}, reward={r}, next step: {err!r}"


@probe("P11b")
def _():
    """walker refuses inf actions and wrong-shaped actions of the right size"""
    env = _walker()
    env.reset(seed=0, options={"task": [0.0, 6.0]})
    e1 = _raises(lambda: env.step(np.array([np.inf, 0, 0, 0])))
    e2 = _raises(lambda: env.step(np.zeros((2, 2))))
    return bool(e1 and e2), f"inf: {e1!r}; (2,2): {e2!r}"


@probe("P12a")
def _():
    """a Box of shape (0,) is refused by every teacher with one message"""
    from gymnasium import spaces

    box = spaces.Box(np.zeros(0), np.zeros(0), dtype=np.float64)
    msgs = {}
    for name in ("random", "oracle", "riac", "covar-gmm", "alp-gmm", "rl-teacher"):
        msgs[name] = _raises(lambda name=name: baselines.make(name, box))
    ok = all(m and "empty" in m or (m and "non-empty" in m) for m in msgs.values())
    return ok, "; ".join(f"{k}: {v!r}" for k, v in msgs.items())


@probe("P12b")
def _():
    """PointMassReach(task_bounds=[[0, 1]]) gives a clear error"""
    from teacher_student_env.envs.point_mass import PointMassReachEnv

    err = _raises(lambda: PointMassReachEnv(task_bounds=[[0, 1]]))
    return bool(err and "task_bounds" in err), repr(err)


@probe("P13")
def _():
    """TeacherStudentEnv(StumpTracks, rgb_array): reset() then render()"""
    from teacher_student_env.envs.teacher_student import TeacherStudentEnv
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv

    env = TeacherStudentEnv(StumpTracksEnv, render_mode="rgb_array", max_episodes=2)
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # noqa: BLE001
        return False, f"{type(exc).__name__}: {exc}"
    return isinstance(frame, np.ndarray) and frame.ndim == 3, f"frame shape {getattr(frame, 'shape', None)}"


@probe("M1")
def _():
    """garbage bytes in teacher.json: error names the file"""
    from teacher_student_env.serialization import load_json

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "teacher.json"
        p.write_bytes(b"\xff\xfe\x00garbage\x80")
        err = _raises(lambda: load_json(p))
    return bool(err and "teacher.json" in err and err.startswith("ValueError")), repr(err)


def _cli(*args, cwd=None, timeout=120):
    env = dict(os.environ, PYTHONPATH=os.environ.get("PYTHONPATH", ""), RAY_AUTH_MODE="disabled")
    p = subprocess.run([sys.executable, "-m", "teacher_student_env.cli", *args], cwd=cwd,
                       capture_output=True, text=True, timeout=timeout, env=env, check=False)
    return p.returncode, p.stdout + p.stderr


@probe("M2")
def _():
    """corrupt experiment.json: error names the file"""
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "experiment.json").write_text("{not json")
        rc, out = _cli("bench", "toy_space", "--scale", "0.01", "--out", d, "--executor", "inline",
                       "--teachers", "random", "--seeds", "1")
    last = out.strip().splitlines()[-1] if out.strip() else ""
    return (rc != 0 and "experiment.json" in last and "Traceback" not in out), f"rc={rc}: {last[:150]}"


@probe("M3")
def _():
    """tse bench --out pointing at a file: clear error"""
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "afile"
        f.write_text("x")
        rc, out = _cli("bench", "toy_space", "--scale", "0.01", "--out", str(f), "--executor",
                       "inline", "--teachers", "random", "--seeds", "1")
    last = out.strip().splitlines()[-1] if out.strip() else ""
    return (rc != 0 and "Traceback" not in out and "afile" in last), f"rc={rc}: {last[:150]}"


@probe("M4")
def _():
    """tse bench --teachers , is refused"""
    with tempfile.TemporaryDirectory() as d:
        rc, out = _cli("bench", "toy_space", "--scale", "0.01", "--out", d, "--dry-run",
                       "--teachers", ",")
    last = out.strip().splitlines()[-1] if out.strip() else ""
    return (rc != 0 and "--teachers" in out), f"rc={rc}: {last[:150]}"


def _train(*args):
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "afile").write_text("x")
        rc, out = _cli("train", "--env", "toy", "--student", "toy", "--teacher", "random",
                       "--steps", "200", "--no-progress", *args, cwd=d)
        made = (Path(d) / "new").exists()
    last = out.strip().splitlines()[-1] if out.strip() else ""
    return rc, out, last, made


@probe("M5")
def _():
    """tse train --out pointing at a file: clear error"""
    rc, out, last, _ = _train("--out", "afile")
    return (rc != 0 and "Traceback" not in out and "afile" in last), f"rc={rc}: {last[:150]}"


@probe("M6")
def _():
    """tse train --student-param bogus=1 (toy): names the parameter and the allowed ones"""
    rc, out, last, _ = _train("--out", "new", "--student-param", "bogus=1")
    ok = rc != 0 and "Traceback" not in out and "bogus" in last and "n_dims" in last
    return ok, f"rc={rc}: {last[:150]}"


@probe("M7")
def _():
    """tse train --threshold nan: refused before any directory is made"""
    rc, out, last, made = _train("--out", "new", "--threshold", "nan")
    ok = rc != 0 and "Traceback" not in out and "threshold" in last and not made
    return ok, f"rc={rc}, directory made={made}: {last[:120]}"


def _bench_script(out: str) -> str:
    return (
        "import sys\n"
        "from teacher_student_env.experiments import run_experiment\n"
        f"run_experiment('toy_space', {out!r}, scale=1.0, executor='local', workers=2,"
        " teachers=['riac'], seeds=4)\n"
    )


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-eo", "pid,ppid,args"], capture_output=True, text=True, check=False).stdout
    kids = []
    for line in out.splitlines()[1:]:
        parts = line.split(None, 2)
        if len(parts) >= 2 and parts[1] == str(pid):
            kids.append(int(parts[0]))
    return kids


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


@probe("P4")
def _():
    """killing the tse bench driver (SIGKILL) kills its workers and resource tracker"""
    with tempfile.TemporaryDirectory() as d:
        proc = subprocess.Popen([sys.executable, "-c", _bench_script(d)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.time() + 60
        kids: list[int] = []
        while time.time() < deadline:
            kids = _children(proc.pid)
            if len(kids) >= 3:
                break
            time.sleep(0.2)
        time.sleep(1.0)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        time.sleep(5.0)
        alive = [k for k in kids if _alive(k)]
        for k in alive:
            os.kill(k, signal.SIGKILL)
    return (kids and not alive), f"children {len(kids)}, alive 5 s after the kill: {len(alive)}"


@probe("P5")
def _():
    """corrupt spec.json in a bench run directory: run redone, not dropped by plot"""
    from teacher_student_env.experiments import run_experiment
    from teacher_student_env.experiments.analysis import load_results

    with tempfile.TemporaryDirectory() as d:
        kw = {"scale": 0.01, "executor": "inline", "teachers": ["random"], "seeds": 1,
              "log": lambda m: None}
        run_experiment("toy_space", d, **kw)
        spec = next(Path(d).glob("runs/*/*/seed_*/spec.json"))
        spec.write_text('{"spec": {"trunc')
        s = run_experiment("toy_space", d, **kw)
        rs = load_results(d)
    return (s["ran"] == 1 and len(rs.runs) == s["total"] and not rs.invalid), f"total={s['total']}, ran again={s['ran']}, runs plotted={len(rs.runs)}, invalid={rs.invalid}"


if __name__ == "__main__":
    print("summary:", " ".join(f"{p}={r}" for p, r, _ in RESULTS))
