"""Input checking at the API boundary.

Each helper raises :class:`~sensorplan.models.errors.InputError` naming the
field; inside the toolkit, inputs are trusted.
"""
from __future__ import annotations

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


def positive_int(field: str, value, minimum: int = 1) -> int:
    """An integer >= ``minimum``."""
    if isinstance(value, bool):
        raise InputError(field, f"expected an integer >= {minimum}, got {value!r}")
    try:
        as_int = int(value)
    except (TypeError, ValueError):
        raise InputError(field, f"expected an integer >= {minimum}, got {value!r}") from None
    if as_int != value and not (isinstance(value, str) and str(as_int) == value.strip()):
        raise InputError(field, f"expected an integer >= {minimum}, got {value!r}")
    if as_int < minimum:
        raise InputError(field, f"expected an integer >= {minimum}, got {as_int}")
    return as_int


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
