"""Record Hexagon Tracks rollouts from the original walker env, and pack the test data.

Standalone (numpy and the standard library only; it does not import this package), so that it
runs in a scratch venv beside the original's dependencies. It never ships the original's code:
``record`` imports the original's ``bipedal_walker_continuous.py`` from a path given on the
command line (flowersteam/teachDeepRL at commit 747cda2, ``teachDRL/gym_flowers/envs/``).

``record`` (in a venv with gym==0.26.2, Box2D==2.3.10, numpy==1.23.5; Python 3.11)::

    python benchmarks/record_hexagon_reference.py record PATH/bipedal_walker_continuous.py \\
        --cases benchmarks/hexagon_contact_cases.json --out /tmp/hexagon_contact.json.gz

plays each case of the ``--cases`` file (``walker``, ``task``, ``seed``, ``steps`` and a scripted
open-loop gait: a ``name``; per actuator ``amplitude``, ``phase``, ``offset`` and one ``period`` in steps,
``a_j(t) = clip(A_j sin(2 pi t / period + phi_j) + c_j, -1, 1)``, rounded to float32 and played
as float32 values) with the runner settings of ``../shared/walker_reference/README.md``:
``np_random = RandomState(seed)``, ``INITIAL_RANDOM = 0``, ``numpy.random.seed(seed)`` before
``reset``. Per step it records the observation, reward, done, the hull's x and whether a walker
body touches a hexagon (a touching Box2D contact between a walker fixture and a hexagon
fixture, read from the original's world after the step). ``--check-shared FILE`` instead replays
the 36 open-loop cases of ``original_hexagon_rollouts.json.gz`` (gaits rebuilt at full
precision) and prints the largest difference from that recording, to check this runner; with
``--out`` it writes the steps at which each of them touched a hexagon (``pack
--shared-contacts``).

``pack`` (any Python with numpy)::

    python benchmarks/record_hexagon_reference.py pack \\
        ../shared/walker_reference/original_hexagon_rollouts.json.gz /tmp/hexagon_contact.json.gz \\
        --shared-contacts /tmp/hexagon_shared_contacts.json.gz \\
        --out tests/data/walker_reference_hexagon.json.gz

writes the test file described in ``tests/data/README.md``.
"""

from __future__ import annotations

import argparse
import gzip
import importlib.util
import json
import sys

import numpy as np

#: observations are kept every OBS_EVERY-th step in the test file (step 0: the reset)
OBS_EVERY = 3
_NOISE = {"sine_a0.3_p40": 0.05, "sine_a0.9_p40": 0.1}
_LEG_SIZE = {"default": "default", "short": "short", "quadruped": "quadru"}


def _sig7(v: float) -> float:
    return float(f"{v:.7g}")


def _open_loop(gait: str, n: int, steps: int) -> np.ndarray:
    """The shared file's open-loop gaits at full precision (its README's rule)."""
    if gait == "zero":
        return np.zeros((steps, n))
    _, a, p = gait.split("_")
    amp, period = float(a[1:]), float(p[1:])
    phases = []
    for k in range(n // 2):
        base = np.pi * (k % 2) + (np.pi / 2) * (k // 2)
        phases += [base, base + np.pi / 2]
    t = np.arange(steps)[:, None]
    noise = np.random.RandomState(0).randn(steps, n)
    return np.clip(amp * np.sin(2 * np.pi * t / period + np.array(phases)) + _NOISE[gait] * noise, -1, 1)


def _scripted(spec: dict, steps: int) -> np.ndarray:
    """A scripted case's actions, as float32 values."""
    amp, ph, off = (np.asarray(spec[k], dtype=np.float64) for k in ("amplitude", "phase", "offset"))
    t = np.arange(steps)[:, None]
    a = np.clip(amp * np.sin(2 * np.pi * t / float(spec["period"]) + ph) + off, -1.0, 1.0)
    return a.astype(np.float32)


def _load_original(path: str):
    spec = importlib.util.spec_from_file_location("original_bipedal_walker_continuous", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.BipedalWalkerContinuous


def _touches_hexagon(env, hexagons) -> bool:
    """A touching contact between a hexagon body and a walker body (pybox2d compares bodies
    with ``==``, as the original's contact detector does; its Python wrappers are not unique)."""
    walker = [env.hull, *env.legs]
    for c in env.world.contacts:
        if not c.touching:
            continue
        ba, bb = c.fixtureA.body, c.fixtureB.body
        if (any(ba == h for h in hexagons) and any(bb == w for w in walker)) or \
                (any(bb == h for h in hexagons) and any(ba == w for w in walker)):
            return True
    return False


def _rollout(cls, walker: str, task, seed: int, actions: np.ndarray) -> dict:
    env = cls()
    env.my_init({"leg_size": _LEG_SIZE[walker]})
    env.np_random = np.random.RandomState(seed)
    env.INITIAL_RANDOM = 0
    env.set_environment(poly_shape=list(task))
    np.random.seed(seed)
    obs = env.reset()
    # the hexagon bodies: the static bodies with a polygon fixture (ground pieces are edges)
    hexagons = [b for b in env.terrain if b.fixtures[0].shape.type == 2]
    hexagons.sort(key=lambda b: min(v[0] for v in b.fixtures[0].shape.vertices))
    rec = {"obs": [obs.tolist()], "reward": [], "done": [], "hull_x": [float(env.hull.position[0])],
           "hexagon_contact": [],
           "hexagons": [[list(map(float, v)) for v in b.fixtures[0].shape.vertices] for b in hexagons],
           "terrain_x": [float(v) for v in env.terrain_x], "terrain_y": [float(v) for v in env.terrain_y]}
    for a in actions:
        obs, r, done, _ = env.step(np.asarray(a, dtype=np.float64))
        rec["obs"].append(obs.tolist())
        rec["reward"].append(float(r))
        rec["done"].append(bool(done))
        rec["hull_x"].append(float(env.hull.position[0]))
        rec["hexagon_contact"].append(_touches_hexagon(env, hexagons))
        if done:
            break
    env.close()
    return rec


def _record(args: argparse.Namespace) -> None:
    cls = _load_original(args.original)
    if args.check_shared:
        with gzip.open(args.check_shared, "rt") as f:
            shared = json.load(f)
        worst, contacts = 0.0, []
        for i, case in enumerate(shared["cases"]):
            n = len(case["actions"][0])
            acts = _open_loop(case["gait"], n, 300)
            rec = _rollout(cls, case["walker"], case["task"], case["seed"], acts)
            obs = np.abs(np.array(rec["obs"]) - np.array(case["obs"])).max()
            rew = np.abs(np.array(rec["reward"]) - np.array(case["reward"])).max()
            hexa = max(np.abs(np.array(a) - np.array(b)).max() for a, b in zip(
                rec["hexagons"], sorted(case["hexagons"], key=lambda p: min(v[0] for v in p))))
            same_end = len(rec["reward"]) == len(case["reward"])
            worst = max(worst, obs, rew)
            contacts.append([t for t, c in enumerate(rec["hexagon_contact"]) if c])
            print(i, case["walker"], case["gait"], case["seed"], f"obs {obs:.2g} reward {rew:.2g} "
                  f"hexagons {hexa:.2g} same end {same_end} contact steps {sum(rec['hexagon_contact'])}")
        print("largest difference", worst)
        if args.out:
            with gzip.open(args.out, "wt") as f:
                json.dump({"hexagon_contact_steps": contacts}, f)
        return
    with open(args.cases) as f:
        specs = json.load(f)
    out = []
    for spec in specs:
        acts = _scripted(spec["gait"], spec["steps"])
        rec = _rollout(cls, spec["walker"], spec["task"], spec["seed"], acts)
        rec.update(walker=spec["walker"], task=list(spec["task"]), seed=spec["seed"], gait=spec["gait"]["name"],
                   gait_spec=spec["gait"], actions=acts[: len(rec["reward"])].tolist())
        print(spec["walker"], spec["seed"], "steps", len(rec["reward"]), "done", rec["done"][-1],
              "contact steps", sum(rec["hexagon_contact"]), "hull x", round(rec["hull_x"][-1], 3))
        out.append(rec)
    import Box2D
    import gym
    meta = {"source": "flowersteam/teachDeepRL 747cda2 teachDRL/gym_flowers/envs/bipedal_walker_continuous.py",
            "settings": {"INITIAL_RANDOM": 0, "np_random": "RandomState(seed)",
                         "global_numpy_seed": "np.random.seed(seed) before reset",
                         "gym": gym.__version__, "Box2D": Box2D.__version__, "numpy": np.__version__,
                         "python": sys.version.split()[0]}}
    with gzip.open(args.out, "wt") as f:
        json.dump({**meta, "cases": out}, f)


def _float32_repr(v: float) -> float:
    """The shortest decimal that reads back (through float32) as the float32 ``v``."""
    return float(np.format_float_positional(np.float32(v), unique=True, trim="-"))


def _pack(args: argparse.Namespace) -> None:
    with gzip.open(args.shared, "rt") as f:
        shared = json.load(f)
    with gzip.open(args.contact, "rt") as f:
        contact = json.load(f)
    tracks: list[dict] = []
    keys: dict[tuple, int] = {}

    def track_index(case: dict, hexagons_sorted: list) -> int:
        key = (tuple(case["task"]), case["seed"])
        if key not in keys:
            tr = {"task": case["task"], "seed": case["seed"], "terrain_x": case["terrain_x"],
                  "terrain_y": case["terrain_y"], "hexagons": hexagons_sorted}
            for k in ("hexagon_anchors", "hexagon_offsets"):
                if k in case:
                    tr[k] = case[k]
            keys[key] = len(tracks)
            tracks.append(tr)
        elif tracks[keys[key]]["hexagons"] != hexagons_sorted:
            raise SystemExit(f"two recordings of task {key[0]}, seed {key[1]} hold other hexagons")
        return keys[key]

    if args.shared_contacts:  # the original's contact steps in the shared file's cases
        with gzip.open(args.shared_contacts, "rt") as f:
            for case, steps in zip(shared["cases"], json.load(f)["hexagon_contact_steps"]):
                case["hexagon_contact_steps"] = steps
    cases, scripted = [], {}
    for case in shared["cases"] + contact["cases"]:
        hexagons = sorted(case["hexagons"], key=lambda p: min(v[0] for v in p))
        n_steps = len(case["reward"])
        steps = list(range(0, n_steps + 1, OBS_EVERY))
        if steps[-1] != n_steps:
            steps.append(n_steps)  # the last observation (the end of the episode) too
        out = {"walker": case["walker"], "task": case["task"], "seed": case["seed"], "gait": case["gait"],
               "track": track_index(case, hexagons), "n_steps": n_steps,
               "end": n_steps - 1 if case["done"][-1] else None, "obs_steps": steps,
               "obs": [[_sig7(v) for v in case["obs"][s]] for s in steps],
               "reward": [_sig7(v) for v in case["reward"]]}
        if "hexagon_contact_steps" in case:
            out["hexagon_contact_steps"] = case["hexagon_contact_steps"]
        if "hexagon_contact" in case:
            out["hexagon_contact_steps"] = [t for t, c in enumerate(case["hexagon_contact"]) if c]
            key = f"{case['walker']}/{case['gait']}"
            acts = [[_float32_repr(v) for v in row] for row in case["actions"]]
            old = scripted.setdefault(key, {"spec": case["gait_spec"], "actions": acts})
            if old["actions"][: len(acts)] != acts[: len(old["actions"])]:
                raise SystemExit(f"two cases of {key} played other actions")
            if len(acts) > len(old["actions"]):
                old["actions"] = acts
        cases.append(out)
    data = {"kind": "hexagon", "source": shared["source"],
            "settings": {**shared["settings"], **contact["settings"]},
            "tracks": tracks, "scripted_gaits": scripted, "cases": cases}
    with gzip.open(args.out, "wt", compresslevel=9) as f:
        json.dump(data, f, separators=(",", ":"))
    print(f"{len(cases)} cases, {len(tracks)} tracks -> {args.out}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    rec = sub.add_parser("record", help="run the original env (path to bipedal_walker_continuous.py)")
    rec.add_argument("original")
    rec.add_argument("--cases", help="JSON list of scripted cases")
    rec.add_argument("--out", help="gzipped JSON to write")
    rec.add_argument("--check-shared", help="replay the shared file's open-loop cases instead")
    pack = sub.add_parser("pack", help="write the test data file")
    pack.add_argument("shared")
    pack.add_argument("contact")
    pack.add_argument("--out", required=True)
    pack.add_argument("--shared-contacts", help="the file `record --check-shared --out` wrote")
    args = parser.parse_args(argv)
    if args.cmd == "record":
        if not args.check_shared and not (args.cases and args.out):
            parser.error("record needs --cases and --out (or --check-shared)")
        _record(args)
    else:
        _pack(args)


if __name__ == "__main__":
    main()
