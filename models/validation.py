"""Input checking at the API boundary.

Each helper raises :class:`~sensorplan.models.errors.InputError` naming the
field; inside the toolkit, inputs are trusted.
"""
from __future__ import annotations

import os

import numpy as np

from sensorplan.models.errors import InputError


def as_array(field: str, value, shape: tuple | None = None, ndim: int | None = None) -> np.ndarray:
    """Convert ``value`` to a finite float array, optionally of a given shape.

    ``shape`` entries may be ``None`` for "any size".
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, f"expected numbers, got {value!r}") from None
    if ndim is not None and arr.ndim != ndim:
        raise InputError(field, f"expected a {ndim}-d array, got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "x".join("?" if s is None else str(s) for s in shape)
            raise InputError(field, f"expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(field, "contains NaN or infinite values")
    return arr


def square_matrix(field: str, value, n: int | None = None) -> np.ndarray:
    """A finite square matrix (n x n if ``n`` is given); scalars become 1 x 1."""
    arr = as_array(field, value)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise InputError(field, f"expected a square matrix, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise InputError(field, f"expected shape {n}x{n}, got {arr.shape}")
    return arr


def symmetric_psd(field: str, value, n: int | None = None, definite: bool = False,
                  tol: float = 1e-10) -> np.ndarray:
    """A symmetric positive semidefinite (or definite) matrix."""
    arr = square_matrix(field, value, n)
    scale = max(1.0, float(np.max(np.abs(arr))))
    if not np.allclose(arr, arr.T, rtol=0.0, atol=tol * scale):
        raise InputError(field, "matrix is not symmetric")
    min_eig = float(np.min(np.linalg.eigvalsh(0.5 * (arr + arr.T))))
    if definite and min_eig <= tol * scale:
        raise InputError(field, f"matrix is not positive definite (min eigenvalue {min_eig:.3g})")
    if min_eig < -tol * scale:
        raise InputError(field, f"matrix is indefinite (min eigenvalue {min_eig:.3g})")
    return 0.5 * (arr + arr.T)


def as_float(field: str, value) -> float:
    """``float(value)``, or InputError naming ``field`` (ranges are the caller's to check)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(field, f"expected a number, got {value!r}") from None


def positive_int(field: str, value, minimum: int = 1, maximum: int = 2**63 - 1) -> int:
    """An integer in ``[minimum, maximum]`` (by default, one that fits in int64)."""
    wanted = f"an integer from {minimum} to {maximum}"
    if isinstance(value, bool):
        raise InputError(field, f"expected {wanted}, got {value!r}")
    if isinstance(value, str) and len(value.strip()) > 40:
        raise InputError(field, f"expected {wanted}, got {len(value.strip())} characters")
    try:
        as_int = int(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(field, f"expected {wanted}, got {_shown(value)}") from None
    if as_int != value and not (isinstance(value, str) and str(as_int) == value.strip()):
        raise InputError(field, f"expected {wanted}, got {_shown(value)}")
    if not minimum <= as_int <= maximum:
        raise InputError(field, f"expected {wanted}, got {_shown(as_int)}")
    return as_int


def _shown(value, width: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= width else text[:width - 3] + "..."


def parse_vector(field: str, text: str, length: int | None = None) -> np.ndarray:
    """Parse ``"1,2,3"`` into a float vector (CLI options such as ``--x0``)."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(field, f"expected comma-separated numbers, got {text!r}") from None
    if length is not None and len(values) != length:
        raise InputError(field, f"expected {length} comma-separated numbers, got {len(values)}")
    return as_array(field, values)


def path_name(field: str, path) -> str:
    """A file or folder name the operating system can take (each component <= 255 bytes, the whole
    <= 4095 bytes); checked before anything touches it, since the OS answers ENAMETOOLONG late."""
    text = os.fspath(path)
    if not text or "\0" in text:
        raise InputError(field, f"{text!r} is not a valid path")
    encoded = os.fsencode(text)
    if len(encoded) > 4095:
        raise InputError(field, f"the path is {len(encoded)} bytes long; the limit is 4095")
    longest = max((len(os.fsencode(part)) for part in text.replace("\\", "/").split("/")), default=0)
    if longest > 255:
        raise InputError(field, f"a path component is {longest} bytes long; the limit is 255")
    return text
