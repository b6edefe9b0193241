"""Grid expansion, point keys, per-point seeds and grid overrides.

A grid is a mapping of axis names to sequences of JSON scalars (int, float,
str, bool). Its points are the Cartesian product of the axes, in the order the
axes and values are declared. A point is identified by its *key*, the canonical
JSON of its parameters, never by its position: adding a value to an axis
leaves the key, the seed and the stored row of every other point unchanged.

Overrides come from ``--set axis=v1,v2`` (strings, coerced by the type of the
study's own values on that axis) and from a TOML / YAML / JSON config file
(typed values, checked against the same types). Every problem is an
:class:`~sensorplan.models.errors.InputError` naming the field, raised before
anything is written.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from sensorplan.models.errors import InputError

_SCALARS = (bool, int, float, str)
MAX_REPLICATES = 1_000_000
#: Rows one sweep may plan: each planned row takes about TASK_BYTES of memory before any work starts.
MAX_ROWS = 1_000_000
TASK_BYTES = 600
MAX_INT = 2**63 - 1  # grid values, seeds: what SQLite, Parquet and numpy can hold
CONFIG_KEYS = ("grid", "replicates", "seed")
MAX_CONFIG_BYTES = 16 * 2**20


@dataclass(frozen=True)
class Task:
    """One (grid point, replicate) to compute.

    Attributes
    ----------
    index : int
        Position of the point in this run's grid (for ordering tables only).
    point : dict
        Axis name -> value.
    point_key : str
        Canonical JSON of ``point``; with ``replicate``, the identity of the row.
    replicate : int
        0-based replicate number.
    seed : int
        63-bit seed for ``numpy.random.default_rng(seed)``.
    param_hash : str
        Hash of (study, version, point, replicate, seed): a stored row with
        another hash is stale and ignored.
    """

    index: int
    point: dict
    point_key: str
    replicate: int
    seed: int
    param_hash: str


def point_key(point: Mapping[str, object]) -> str:
    """Canonical JSON of a grid point (sorted keys, no spaces)."""
    return json.dumps(dict(point), sort_keys=True, separators=(",", ":"))


def expand(grid: Mapping[str, Sequence]) -> list[dict]:
    """Cartesian product of the axes, first axis varying slowest."""
    names = list(grid)
    return [dict(zip(names, values)) for values in itertools.product(*(grid[n] for n in names))]


def derive_seed(study: str, point: Mapping[str, object], replicate: int, base_seed: int,
                ignore: Sequence[str] = ()) -> int:
    """Seed of one (point, replicate), from ``numpy.random.SeedSequence``.

    The entropy is the study's base seed and a SHA-256 digest of the study name
    and the point's parameters (less the axes in ``ignore``, which then share
    seeds: common random numbers for paired comparisons); the replicate number
    is the spawn key. The result depends on nothing else, so it is the same
    serially, on any number of workers and on any cluster.
    """
    seeded = {k: v for k, v in point.items() if k not in set(ignore)}
    digest = hashlib.sha256(f"{study}\0{point_key(seeded)}".encode()).digest()
    words = [int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4)]
    sequence = np.random.SeedSequence([base_seed, *words], spawn_key=(replicate,))
    return int(sequence.generate_state(1, np.uint64)[0]) >> 1


def param_hash(study: str, version: str, key: str, replicate: int, seed: int) -> str:
    text = json.dumps([study, version, key, replicate, seed], separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def excluded(point: Mapping[str, object], exclude: Sequence[Mapping[str, object]]) -> bool:
    """Whether ``point`` matches every item of one of the ``exclude`` mappings."""
    return any(all(point.get(axis) == value for axis, value in rule.items()) for rule in exclude)


def tasks(study, grid: Mapping[str, Sequence], replicates: int, base_seed: int) -> list[Task]:
    """Every (point, replicate) of ``grid`` for ``study`` (less its ``exclude`` points), with seeds and hashes."""
    ignore = tuple(getattr(study, "seed_ignores", ()))
    rules = tuple(getattr(study, "exclude", ()))
    out = []
    for index, point in enumerate(p for p in expand(grid) if not excluded(p, rules)):
        key = point_key(point)
        for replicate in range(replicates):
            seed = derive_seed(study.name, point, replicate, base_seed, ignore)
            out.append(Task(index, point, key, replicate, seed,
                            param_hash(study.name, study.version, key, replicate, seed)))
    return out


# ---------------------------------------------------------------- validation


def axis_kind(values: Sequence) -> type:
    """The type every value of an axis shares: bool, int, float or str."""
    kinds = {type(v) for v in values}
    if kinds <= {bool}:
        return bool
    if kinds <= {int}:
        return int
    if kinds <= {int, float} and bool not in kinds:
        return float
    if kinds <= {str}:
        return str
    names = ", ".join(sorted(k.__name__ for k in kinds))
    raise InputError("grid", f"axis mixes value types ({names}); use one of bool, int, float, str")


def check_axis(name: str, values, field: str) -> list:
    """An axis as a list of distinct scalars, or an InputError naming ``field``."""
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
        raise InputError(field, f"axis {name!r} must be a list of values, got {type(values).__name__}")
    values = [v.item() if isinstance(v, np.generic) else v for v in values]
    if not values:
        raise InputError(field, f"axis {name!r} is empty: a grid axis needs at least one value")
    for v in values:
        if not isinstance(v, _SCALARS):
            raise InputError(field, f"axis {name!r}: value {v!r} is not a number, string or bool")
        if isinstance(v, float) and not math.isfinite(v):
            raise InputError(field, f"axis {name!r}: value {v!r} is not finite")
        if isinstance(v, int) and not -MAX_INT - 1 <= v <= MAX_INT:
            raise InputError(field, f"axis {name!r}: integer {_digits(v)} does not fit in 64 bits")
        if isinstance(v, str) and len(v) > 1000:
            raise InputError(field, f"axis {name!r}: a value of {len(v)} characters (at most 1000)")
    if len({json.dumps(v) for v in values}) != len(values):
        raise InputError(field, f"axis {name!r} repeats a value: {values}")
    axis_kind(values)
    return values


def _digits(value: int) -> str:
    text = str(value)
    return text if len(text) <= 24 else f"{text[:8]}...({len(text)} digits)"


def check_size(grid: Mapping[str, Sequence], replicates: int, field: str) -> int:
    """The number of rows of a sweep, refused up front when it exceeds :data:`MAX_ROWS`."""
    rows = math.prod(len(v) for v in grid.values()) * replicates
    if rows > MAX_ROWS:
        shape = " x ".join(str(len(v)) for v in grid.values())
        raise InputError(field, f"the sweep would have {shape} points x {replicates} replicates = {rows:.3g} rows "
                                f"(about {rows * TASK_BYTES / 1e9:.3g} GB to plan); at most {MAX_ROWS:,} rows")
    return rows


def check_seed(value, field: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= int(value) <= MAX_INT:
        shown = _digits(value) if isinstance(value, int) else repr(value)
        raise InputError(field, f"must be an integer from 0 to 2**63-1, got {shown}")
    return int(value)


def check_replicates(value, field: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(field, f"replicates must be a positive integer, got {value!r}")
    if not 1 <= int(value) <= MAX_REPLICATES:
        raise InputError(field, f"replicates must be between 1 and {MAX_REPLICATES}, got {_digits(int(value))}")
    return int(value)


def parse_int(text: str, field: str) -> int:
    if len(text.strip()) > 30:
        raise InputError(field, f"{len(text.strip())} digits is not a usable integer")
    try:
        return int(text.strip())
    except (ValueError, AttributeError):
        raise InputError(field, f"{text!r} is not an integer") from None


_TRUE = {"true", "yes", "on", "1"}
_FALSE = {"false", "no", "off", "0"}


def coerce_text(text: str, kind: type, field: str):
    """Parse one ``--set`` value by the type of the axis' declared values."""
    text = text.strip()
    if not text:
        raise InputError(field, "empty value (write key=v1,v2 with no empty items)")
    if kind is bool:
        if text.lower() in _TRUE | _FALSE:
            return text.lower() in _TRUE
        raise InputError(field, f"{text!r} is not a boolean (true/false)")
    if kind is int:
        if len(text) > 30:
            raise InputError(field, f"{len(text)} digits is not a usable integer")
        try:
            return int(text)
        except ValueError:
            raise InputError(field, f"{text!r} is not an integer") from None
    if kind is float:
        try:
            value = float(text)
        except ValueError:
            raise InputError(field, f"{text!r} is not a number") from None
        if not math.isfinite(value):
            raise InputError(field, f"{text!r} is not finite")
        return value
    return text


def coerce_typed(value, kind: type, field: str):
    """Check one typed config value against the axis type (ints widen to float)."""
    if isinstance(value, np.generic):
        value = value.item()
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        if abs(value) > MAX_INT:
            raise InputError(field, f"integer {_digits(value)} does not fit in 64 bits")
        return float(value)
    if kind is bool and isinstance(value, bool):
        return value
    if kind in (int, float) and isinstance(value, kind) and not isinstance(value, bool):
        if isinstance(value, float) and not math.isfinite(value):
            raise InputError(field, f"{value!r} is not finite")
        return value
    if kind is str and isinstance(value, str):
        if not value.strip():
            raise InputError(field, "empty string value")
        return value
    raise InputError(field, f"{value!r} ({type(value).__name__}) does not match the axis type {kind.__name__}")


def parse_set(items: Sequence[str], kinds: Mapping[str, type]) -> dict:
    """``["axis=v1,v2", ...]`` -> ``{"axis": [v1, v2]}`` (and ``replicates`` / ``seed``)."""
    out: dict = {}
    for item in items or ():
        field = f"--set {item}"
        if "=" not in item:
            raise InputError(field, "expected KEY=V1,V2,...")
        key, _, text = item.partition("=")
        key = key.strip()
        if not key:
            raise InputError(field, "missing key before '='")
        if key in out:
            raise InputError(field, f"key {key!r} is set twice")
        if key == "replicates":
            out[key] = check_replicates(parse_int(text, field), field)
            continue
        if key not in kinds:
            raise InputError(field, f"unknown key {key!r}; axes are: {', '.join(kinds)} (and replicates)")
        if not text.strip():
            raise InputError(field, f"axis {key!r} given no values")
        values = [coerce_text(t, kinds[key], field) for t in text.split(",")]
        out[key] = check_axis(key, values, field)
    return out


def read_config(path: str) -> dict:
    """A TOML (.toml), YAML (.yaml/.yml) or JSON (.json) file as a dict, parsed safely."""
    field = f"--config {path}"
    file = Path(path)
    suffix = file.suffix.lower()
    if suffix not in (".toml", ".yaml", ".yml", ".json"):
        raise InputError(field, "unknown config format; use .toml, .yaml/.yml or .json")
    try:
        size = file.stat().st_size
        if size > MAX_CONFIG_BYTES:
            raise InputError(field, f"the file is {size} bytes; a config is at most {MAX_CONFIG_BYTES}")
        data = file.read_bytes()
    except OSError as exc:
        raise InputError(field, f"cannot read: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
        if suffix == ".toml":
            try:
                import tomllib
            except ModuleNotFoundError:  # pragma: no cover - python < 3.11
                import tomli as tomllib
            parsed = tomllib.loads(text)
        elif suffix == ".json":
            parsed = json.loads(text)
        else:
            import yaml

            parsed = yaml.safe_load(text)
    except Exception as exc:  # noqa: BLE001 - every parser's error becomes one line
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(field, f"cannot parse: {first}") from None
    if not isinstance(parsed, dict):
        raise InputError(field, "must hold a table/mapping with keys grid, replicates, seed")
    return parsed


def parse_config(config: Mapping, kinds: Mapping[str, type], path: str) -> dict:
    """Check a parsed config: ``grid = {axis = [values]}``, ``replicates``, ``seed``."""
    field = f"--config {path}"
    unknown = [k for k in config if k not in CONFIG_KEYS]
    if unknown:
        raise InputError(field, f"unknown key {unknown[0]!r}; allowed: {', '.join(CONFIG_KEYS)}")
    out: dict = {}
    grid = config.get("grid", {})
    if not isinstance(grid, dict):
        raise InputError(f"{field}: grid", "must be a table of axis = [values]")
    for name, values in grid.items():
        where = f"{field}: grid.{name}"
        if name not in kinds:
            raise InputError(where, f"unknown axis {name!r}; axes are: {', '.join(kinds)}")
        if not isinstance(values, list):
            values = [values]
        values = [coerce_typed(v, kinds[name], where) for v in values]
        out[name] = check_axis(name, values, where)
    if "replicates" in config:
        out["replicates"] = check_replicates(config["replicates"], f"{field}: replicates")
    if "seed" in config:
        out["seed"] = check_seed(config["seed"], f"{field}: seed")
    return out
