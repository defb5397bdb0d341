"""Validation of user-supplied values: type, shape, finiteness, immutability.

One vocabulary for the whole package, on the builtin split: a value of the
wrong type raises :class:`ArgumentTypeError` (a ``TypeError``), a wrong shape
:class:`ShapeError`, a number out of range or not finite
:class:`ArgumentValueError` (both ``ValueError``), or the caller's own
``ValueError`` subclass where one names the context better
(``SimulationSetupError``, ``TrimError``...).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import ArgumentTypeError, ArgumentValueError, ShapeError


def as_matrix(value, name: str, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """Return ``value`` as a read-only finite 2-D float array.

    Scalars become 1x1 and 1-D arrays become one row only when ``shape`` asks
    for a single row; otherwise a 1-D array is a column (``B = [0; 3]``).

    Raises
    ------
    ArgumentTypeError
        If ``value`` is not numeric.
    ShapeError
        If the array is not 2-D or has the wrong shape (a ragged nesting included).
    ArgumentValueError
        If it holds NaN or inf.
    """
    arr = _float_array(value, name, "matrix")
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
            hint = ""
            if rows is not None and rows == cols and rows > 1 and sorted(arr.shape) == [1, rows]:
                hint = f"; {rows} numbers make a diagonal, not a matrix. Fix: {name}=np.diag([...]) for a diagonal {name}"
            raise ShapeError(f"{name} has shape {arr.shape}, expected {want}{hint}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ArgumentValueError(f"{name} has a non-finite entry at {tuple(int(i) for i in bad)}: "
                                 f"{arr[tuple(bad)]}")
    arr.setflags(write=False)
    return arr


def as_vector(value, name: str, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a read-only finite 1-D float array of ``size`` entries.

    Raises ``ArgumentTypeError`` (not numeric), ``ShapeError`` (ragged or the wrong
    number of entries) or ``ArgumentValueError`` (NaN or inf).
    """
    arr = _float_array(value, name, "vector").reshape(-1)
    if size is not None and arr.size != size:
        raise ShapeError(f"{name} has {arr.size} entries, expected {size}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise ArgumentValueError(f"{name} has a non-finite entry at index {bad}: {arr[bad]}")
    arr.setflags(write=False)
    return arr


def _float_array(value, name: str, what: str) -> np.ndarray:
    """``np.array(value, dtype=float)``: ArgumentTypeError for non-numbers, ShapeError for ragged nesting."""
    if value is None or isinstance(value, (str, bytes)):
        raise ArgumentTypeError(f"{name} must be a numeric {what}, got {value!r}")
    try:
        return np.array(value, dtype=float)
    except TypeError as exc:
        raise ArgumentTypeError(f"{name} must be a numeric {what}, got {type(value).__name__} ({exc})") from None
    except ValueError as exc:
        if "inhomogeneous" in str(exc) or "sequence" in str(exc):
            raise ShapeError(f"{name} must be a numeric {what} with rows of equal length, got {value!r}") from None
        raise ArgumentTypeError(f"{name} must be a numeric {what}, got {value!r} ({exc})") from None


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, numbers.Real)


def finite_number(value, name: str, error: type[Exception] = ArgumentValueError) -> float:
    """``float(value)`` for a finite real number.

    Raises :class:`ArgumentTypeError` for anything that is no real number (a
    string, None, True) and ``error`` for NaN or inf.
    """
    if not _is_number(value):
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
            value = value.item()
        else:
            raise ArgumentTypeError(f"{name} must be a finite number, got {type(value).__name__} {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise error(f"{name} must be a finite number, got {value!r}")
    return out


def positive_number(value, name: str, error: type[Exception] = ArgumentValueError) -> float:
    """``float(value)`` for a finite number > 0 (``ArgumentTypeError`` for a non-number, else ``error``)."""
    out = finite_number(value, name, error)
    if out <= 0.0:
        raise error(f"{name} must be a finite positive number, got {value!r}")
    return out


def whole_number(value, name: str, minimum: int, error: type[Exception] = ArgumentValueError) -> int:
    """``int(value)`` for an integer >= ``minimum`` (``ArgumentTypeError`` for a non-integer, else ``error``)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ArgumentTypeError(f"{name} must be a whole number >= {minimum}, got {type(value).__name__} "
                                f"{value!r}")
    if value < minimum:
        raise error(f"{name} must be a whole number >= {minimum}, got {value!r}")
    return int(value)


def delay_seconds(value, name: str = "tau", *, positive: bool = False,
                  error: type[Exception] = ArgumentValueError) -> float:
    """A state delay (s) as a float: finite and >= 0 (> 0 with ``positive=True``).

    The one place the package validates a delay: ``LinearDelayModel``,
    ``StateDelay``, ``delay_free(tau=...)`` and the simulator's plants call it.
    Raises :class:`ArgumentTypeError` for a non-number and ``error`` for a
    negative, zero (when ``positive``) or non-finite value.
    """
    out = finite_number(value, f"{name} (s)", error)
    if out < 0.0 or (positive and out == 0.0):
        bound = "> 0" if positive else ">= 0"
        raise error(f"{name} must be a finite delay {bound} s, got {value!r}")
    return out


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


#: what the model-consuming calls read of a vehicle model (trim, linearise, the Jacobians)
MODEL_MEMBERS = ("f", "state_names", "input_names", "disturbance_names", "tau", "model_id")


def require_members(obj, members, name: str, needs: str, fix: str) -> None:
    """:class:`ArgumentTypeError` unless ``obj`` has every attribute in ``members``.

    ``name`` is the argument (``"trim: model"``), ``needs`` what it must be
    (``"a VehicleModel"``), ``fix`` how to make one. A string gets its own hint:
    it is a name that was meant to be built first.

    Examples
    --------
    >>> require_members("nps_auv2", MODEL_MEMBERS, "trim: model", "a VehicleModel",
    ...                 "auv.build_model('nps_auv2')")
    Traceback (most recent call last):
    ...
    auv_symbolic.errors.ArgumentTypeError: trim: model must be a VehicleModel, got the string 'nps_auv2'. Fix: auv.build_model('nps_auv2')
    """
    missing = [m for m in members if not hasattr(obj, m)]
    if not missing:
        return
    got = f"the string {obj!r:.60}" if isinstance(obj, str) else (
        f"{type(obj).__name__} (it has no {', '.join(repr(m) for m in missing[:4])})")
    raise ArgumentTypeError(f"{name} must be {needs}, got {got}. Fix: {fix}")


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as info:
            for line in info:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def require_memory(nbytes: float, what: str, fix: str, error: type[Exception] = ArgumentValueError) -> None:
    """An error before the work when ``what`` needs more than the memory available now.

    The limit is the memory the system reports available (``MemAvailable``) when the
    call starts; where that is unknown, nothing is checked.

    Examples
    --------
    >>> require_memory(1e3, "a small array", "ask for less")   # fits: nothing happens
    """
    free = available_memory()
    if free is not None and nbytes > free:
        raise error(f"{what} would need {_bytes(nbytes)} of memory, and {_bytes(free)} is available. Fix: {fix}")


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} bytes"
