"""Helpers for the names that travel with every matrix."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from .errors import ArgumentTypeError, NameSelectionError, ShapeError

#: State order of every 6-DOF model (README, "Conventions"): NED position, ZYX Euler
#: angles, body linear velocity, body angular velocity.
STATE_NAMES_6DOF: tuple[str, ...] = (
    "x_n", "y_e", "z_d", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
)
#: Disturbance channels of every 6-DOF model: external generalised force in
#: BODY axes (N, N m) and the constant NED current velocity (m/s).
DISTURBANCE_NAMES_6DOF: tuple[str, ...] = (
    "X_ext", "Y_ext", "Z_ext", "K_ext", "M_ext", "N_ext",
    "current_n", "current_e", "current_d",
)


def default_names(prefix: str, count: int) -> tuple[str, ...]:
    """``('x1', 'x2', ...)``: names for matrices given without names."""
    return tuple(f"{prefix}{i + 1}" for i in range(count))


def checked_names(given: Sequence[str] | str | None, prefix: str, count: int, kind: str) -> tuple[str, ...]:
    """``count`` distinct names for a matrix axis (``default_names`` when ``given`` is None).

    A single string is one name, never its characters.
    """
    if given is None:
        return default_names(prefix, count)
    if isinstance(given, str):
        names: tuple[str, ...] = (given,)
    elif isinstance(given, Iterable) and not isinstance(given, (bytes, dict)):
        names = tuple(str(n) for n in given)
    else:
        raise ArgumentTypeError(f"the {kind} names must be a sequence of strings, got {type(given).__name__} "
                                f"{given!r:.60}")
    if len(names) != count:
        raise ShapeError(f"{len(names)} {kind} names given for {count} {kind}s: {names}")
    if len(set(names)) != len(names):
        dupes = sorted({n for n in names if names.count(n) > 1})
        raise ShapeError(f"duplicate {kind} names: {dupes}")
    return names


def indices_of(requested: Iterable[str], available: Sequence[str], kind: str) -> list[int]:
    """Positions of ``requested`` names in ``available``.

    Raises
    ------
    NameSelectionError
        For a name that is not there; the message lists the valid names and
        the closest match.
    """
    import difflib

    if isinstance(requested, str):  # one name, not its characters
        requested = (requested,)
    available = tuple(available)
    out = []
    for name in requested:
        if name not in available:
            close = difflib.get_close_matches(str(name), available, n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise NameSelectionError(
                f"unknown {kind} name {name!r}.{hint} Valid {kind} names: {', '.join(available)}."
            )
        out.append(available.index(name))
    return out
