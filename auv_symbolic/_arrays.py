"""Validation of user-supplied arrays: shape, finiteness, immutability."""

from __future__ import annotations

import math

import numpy as np

from .errors import ShapeError


def as_matrix(value, name: str, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """Return ``value`` as a read-only finite 2-D float array.

    Scalars become 1x1 and 1-D arrays become one row only when ``shape`` asks
    for a single row; otherwise a 1-D array is a column (``B = [0; 3]``).

    Raises
    ------
    ShapeError
        If the array is not 2-D, has the wrong shape, or holds NaN/inf.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a numeric matrix, got {value!r} ({exc})") from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(1, -1) if (shape is not None and shape[0] == 1) else arr.reshape(-1, 1)
    if arr.ndim != 2:
        raise ShapeError(f"{name} must be 2-D, got an array of shape {arr.shape}")
    if shape is not None:
        rows, cols = shape
        if (rows is not None and arr.shape[0] != rows) or (cols is not None and arr.shape[1] != cols):
            want = f"({rows if rows is not None else 'any'}, {cols if cols is not None else 'any'})"
            raise ShapeError(f"{name} has shape {arr.shape}, expected {want}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ShapeError(f"{name} has a non-finite entry at {tuple(int(i) for i in bad)}: {arr[tuple(bad)]}")
    arr.setflags(write=False)
    return arr


def as_vector(value, name: str, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a read-only finite 1-D float array of ``size`` entries."""
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a numeric vector, got {value!r} ({exc})") from None
    if size is not None and arr.size != size:
        raise ShapeError(f"{name} has {arr.size} entries, expected {size}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise ShapeError(f"{name} has a non-finite entry at index {bad}: {arr[bad]}")
    arr.setflags(write=False)
    return arr


def finite_number(value, name: str, error: type[Exception] = ShapeError) -> float:
    """``float(value)``, or ``error`` unless it is a finite number."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        out = math.nan
    if isinstance(value, bool) or not math.isfinite(out):
        raise error(f"{name} must be a finite number, got {value!r}")
    return out


def positive_number(value, name: str, error: type[Exception] = ShapeError) -> float:
    """``float(value)``, or ``error`` unless it is a finite number > 0."""
    out = finite_number(value, name, error)
    if out <= 0.0:
        raise error(f"{name} must be a finite positive number, got {value!r}")
    return out


def whole_number(value, name: str, minimum: int, error: type[Exception] = ShapeError) -> int:
    """``int(value)``, or ``error`` unless it is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise error(f"{name} must be a whole number >= {minimum}, got {value!r}")
    return int(value)


def readonly(arr, dtype=float) -> np.ndarray:
    """A read-only copy of ``arr`` as ``dtype`` (result objects never share writable arrays)."""
    out = np.array(arr, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


class FrozenArrays:
    """Base of the frozen result dataclasses that hold arrays: they unpickle read-only.

    Unpickled arrays come back writeable (always with protocol 5), so each is
    frozen again, with its dtype, before it is set.
    """

    def __setstate__(self, state: dict) -> None:
        for key, value in state.items():
            if isinstance(value, np.ndarray) and value.flags.writeable:
                value = readonly(value, value.dtype)
            object.__setattr__(self, key, value)
