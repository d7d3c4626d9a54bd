"""Plain-data state: JSON that round-trips numpy arrays and generator states exactly.

``state_dict()`` of every teacher returns plain data: dicts, lists, strings, bools, ints,
floats and numpy arrays. :func:`to_json` / :func:`from_json` encode arrays as
``{"__ndarray__": [...], "dtype": ..., "shape": [...]}`` (float64 values survive exactly,
since Python writes the shortest repr that reads back to the same double). Never pickle.
"""

from __future__ import annotations

import json
import math
import os
import uuid
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "BIT_GENERATORS",
    "atomic_write_text",
    "check_writable",
    "from_json",
    "from_plain",
    "load_json",
    "load_state",
    "read_config_file",
    "rng_from_state",
    "rng_state",
    "save_json",
    "save_state",
    "to_json",
    "to_plain",
]

_ARRAY_KEY = "__ndarray__"
_ALLOWED_DTYPES = {"float64", "float32", "int64", "int32", "bool", "uint64", "uint32", "int8", "uint8"}


def to_plain(obj: Any) -> Any:
    """Convert nested state to JSON-ready data (arrays become tagged dicts)."""
    if isinstance(obj, np.ndarray):
        if obj.dtype.name not in _ALLOWED_DTYPES:
            raise ValueError(f"cannot serialise arrays of dtype {obj.dtype}")
        return {_ARRAY_KEY: obj.ravel().tolist(), "dtype": obj.dtype.name, "shape": list(obj.shape)}
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise ValueError(f"state holds a value of type {type(obj).__name__}, which is not plain data")


#: The Python types an array's JSON elements may have, per dtype kind (no coercion: a string,
#: or a bool in a number array, is corrupt data).
_ELEMENT_TYPES = {"f": (int, float), "i": (int,), "u": (int,), "b": (bool,)}


def _array_from_plain(obj: dict[str, Any], where: str, strict: bool) -> np.ndarray:
    def bad(what: str) -> ValueError:
        return ValueError(f"corrupt state at {where or 'the top level'}: {what}")

    extra = set(obj) - {_ARRAY_KEY, "dtype", "shape"}
    if extra:
        raise bad(f"an array holds unexpected keys {sorted(extra)}")
    dtype = obj.get("dtype")
    if dtype not in _ALLOWED_DTYPES:
        raise bad(f"array dtype {dtype!r} is not allowed (one of {sorted(_ALLOWED_DTYPES)})")
    data = obj[_ARRAY_KEY]
    kind = np.dtype(dtype).kind
    allowed = _ELEMENT_TYPES[kind]
    if not isinstance(data, list) or not all(
            type(v) in allowed or (kind != "b" and isinstance(v, int) and not isinstance(v, bool))
            for v in data):
        raise bad(f"array data must be a flat list of {' or '.join(t.__name__ for t in allowed)} "
                  f"values for dtype {dtype}")
    if strict and kind == "f" and not all(math.isfinite(v) for v in data):
        raise bad("array data holds NaN or an infinity (never written: not finite)")
    try:
        arr = np.asarray(data, dtype=dtype)
    except (OverflowError, ValueError, TypeError) as exc:
        raise bad(f"array data does not fit dtype {dtype} ({exc})") from None
    shape = obj.get("shape")
    if not isinstance(shape, list) or not all(type(n) is int and n >= 0 for n in shape):
        raise bad(f"array shape must be a list of ints >= 0; got {shape!r}")
    try:
        return arr.reshape(shape)
    except ValueError as exc:
        raise bad(f"array shape does not match data ({exc})") from None


def _from_plain(obj: Any, where: str, strict: bool) -> Any:
    if isinstance(obj, dict):
        if _ARRAY_KEY in obj:
            return _array_from_plain(obj, where, strict)
        return {k: _from_plain(v, f"{where}.{k}" if where else str(k), strict)
                for k, v in obj.items()}
    if isinstance(obj, list):
        return [_from_plain(v, f"{where}[{i}]", strict) for i, v in enumerate(obj)]
    if strict and isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError(f"corrupt state at {where or 'the top level'}: {obj!r} is not finite "
                         "(never written: not a number this library saves)")
    return obj


def from_plain(obj: Any, *, strict: bool = False) -> Any:
    """Inverse of :func:`to_plain`; ValueError naming the field (``a.b[2]``) of a corrupt
    array: a dtype not allowed, elements of the wrong type (strings, bools in a number array)
    or beyond the dtype's range, a shape that does not fit. ``strict`` (JSON files, which never
    hold them) also refuses NaN and infinities anywhere."""
    return _from_plain(obj, "", strict)


def to_json(state: Any) -> str:
    """Serialise plain-data state to a JSON string."""
    return json.dumps(to_plain(state), allow_nan=False)


def from_json(text: str) -> Any:
    """Parse a JSON string written by :func:`to_json`; ValueError if it is not valid JSON or
    holds a corrupt array, NaN or an infinity (``to_json`` never writes them), naming the
    field."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"corrupt state: not valid JSON ({exc})") from None
    return from_plain(data, strict=True)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half-written).

    The file gets the permissions of any newly created file (``0o666`` less the umask), like
    the logs beside it, not ``mkstemp``'s private ``0o600``: results directories are shared
    (Ray nodes, colleagues running ``tse plot``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = str(path.parent / f".{path.name}.{os.getpid()}.{uuid.uuid4().hex}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with_suppressed_unlink(tmp)
        raise


def check_writable(directory: str | os.PathLike) -> None:
    """OSError (naming ``directory`` and the reason: read-only file system, permission, full
    disk) unless a file can be created there; nothing is left behind."""
    directory = Path(directory)
    probe = directory / f".write-check.{os.getpid()}.{uuid.uuid4().hex}.tmp"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write into {directory} ({exc.strerror})") from None
    try:
        os.write(fd, b"x")
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write into {directory} ({exc.strerror})") from None
    finally:
        os.close(fd)
        with_suppressed_unlink(str(probe))


def with_suppressed_unlink(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def save_json(path: str | os.PathLike, state: Any) -> None:
    """Atomically write plain-data state as JSON."""
    atomic_write_text(path, to_json(state))


def load_json(path: str | os.PathLike) -> Any:
    """Read state written by :func:`save_json`.

    ValueError naming the file when it is not UTF-8 text, not valid JSON, or holds a corrupt
    array; FileNotFoundError (from the OS) when it is missing.
    """
    data = Path(path).read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: corrupt state: not UTF-8 text ({exc.reason} at byte "
                         f"{exc.start})") from None
    try:
        return from_json(text)
    except (ValueError, TypeError, RecursionError) as exc:
        raise ValueError(f"{path}: {exc}") from None


def read_config_file(path: str | os.PathLike, what: str = "config") -> dict[str, Any]:
    """A config file as a dict: ``.toml`` through ``tomllib``, anything else as JSON.
    ValueError naming ``what`` and the file when it cannot be read, is not valid TOML/JSON, or
    does not hold a table/object."""
    import tomllib

    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{what} {path}: cannot read it ({exc})") from None
    kind = "TOML" if path.suffix == ".toml" else "JSON"
    try:
        out = tomllib.loads(data.decode()) if kind == "TOML" else json.loads(data)
    except (UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{what} {path}: not valid {kind} ({exc})") from None
    if not isinstance(out, dict):
        raise ValueError(f"{what} {path}: must hold a table/object")  # noqa: TRY004 (a bad file)
    return out


_NPZ_KEY = "__npz__"


def save_state(path: str | os.PathLike, state: Any, *, min_array_size: int = 4096) -> Path | None:
    """Atomically write plain-data state as JSON at ``path``, with every array of at least
    ``min_array_size`` elements (a neural teacher's weights, say) in a sidecar ``.npz`` beside it
    (binary, ``np.savez``; read back with ``allow_pickle=False``) instead of as JSON numbers.

    Returns the sidecar's path, or None when no array was large enough. A network of a million
    weights takes megabytes and milliseconds this way, not tens of megabytes and seconds.
    """
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}

    def split(obj: Any) -> Any:
        if isinstance(obj, np.ndarray) and obj.size >= min_array_size:
            if obj.dtype.name not in _ALLOWED_DTYPES:
                raise ValueError(f"cannot serialise arrays of dtype {obj.dtype}")
            key = f"a{len(arrays)}"
            arrays[key] = obj
            return {_NPZ_KEY: key}
        if isinstance(obj, dict):
            return {k: split(v) for k, v in obj.items()}
        if isinstance(obj, (list, tuple)):
            return [split(v) for v in obj]
        return obj

    plain = split(state)
    sidecar = path.with_suffix(".npz") if arrays else None
    if sidecar is not None:
        tmp = sidecar.parent / f".{sidecar.name}.{os.getpid()}.{uuid.uuid4().hex}.tmp"
        try:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, sidecar)
        except BaseException:
            with_suppressed_unlink(str(tmp))
            raise
    save_json(path, {"arrays_file": None if sidecar is None else sidecar.name, "state": plain})
    return sidecar


def load_state(path: str | os.PathLike) -> Any:
    """Read state written by :func:`save_state` (its sidecar ``.npz`` included); ValueError
    naming the file when either is corrupt or an array is missing."""
    path = Path(path)
    data = load_json(path)
    if not isinstance(data, dict) or "state" not in data or "arrays_file" not in data:
        raise ValueError(f"{path}: corrupt state: not a file written by save_state")
    name = data["arrays_file"]
    if name is None:
        return data["state"]
    if not isinstance(name, str) or Path(name).name != name:
        raise ValueError(f"{path}: corrupt state: bad arrays_file {name!r}")
    sidecar = path.parent / name
    try:
        with np.load(sidecar, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError) as exc:
        raise ValueError(f"{sidecar}: corrupt state: {exc}") from None

    def join(obj: Any) -> Any:
        if isinstance(obj, dict):
            if set(obj) == {_NPZ_KEY}:
                key = obj[_NPZ_KEY]
                if key not in arrays:
                    raise ValueError(f"{sidecar}: corrupt state: array {key!r} is missing")
                arr = arrays[key]
                if arr.dtype.name not in _ALLOWED_DTYPES:
                    raise ValueError(f"{sidecar}: corrupt state: array dtype {arr.dtype} is not allowed")
                return arr
            return {k: join(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [join(v) for v in obj]
        return obj

    return join(data["state"])


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """The generator's bit-generator state as plain data (PCG64's state holds Python ints)."""
    return to_plain(rng.bit_generator.state)


#: The bit generators whose state :func:`rng_from_state` restores (numpy's own).
BIT_GENERATORS: dict[str, type] = {
    "PCG64": np.random.PCG64,
    "PCG64DXSM": np.random.PCG64DXSM,
    "Philox": np.random.Philox,
    "SFC64": np.random.SFC64,
    "MT19937": np.random.MT19937,
}


def rng_from_state(state: dict[str, Any]) -> np.random.Generator:
    """Rebuild a generator from :func:`rng_state`; ValueError when the state is not valid.

    Only the bit generators of :data:`BIT_GENERATORS` are accepted (looked up in that table,
    never by name in ``np.random``: a name such as ``"seed"`` must not reach
    ``np.random.seed``). The global numpy generator is never touched.
    """
    if not isinstance(state, dict):
        raise ValueError(f"corrupt generator state: expected a dict; got {type(state).__name__}")  # noqa: TRY004 (corrupt data is a ValueError)
    name = state.get("bit_generator")
    if not isinstance(name, str) or name not in BIT_GENERATORS:
        raise ValueError(
            f"corrupt generator state: bit_generator must be one of {sorted(BIT_GENERATORS)}; "
            f"got {name!r}")
    try:
        bit_gen = BIT_GENERATORS[name](0)
        bit_gen.state = from_plain(state)
    except (KeyError, TypeError, AttributeError, ValueError, OverflowError) as exc:
        raise ValueError(f"corrupt generator state: {exc}") from None
    return np.random.Generator(bit_gen)
