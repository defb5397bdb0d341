"""One exception family for every user-facing failure.

Every message says what was wrong, where, and what to do about it.  The CLI
turns any :class:`AuvSymbolicError` into a one-line message and exit code 2.
"""

from __future__ import annotations


class AuvSymbolicError(Exception):
    """Base class of every error this package raises on purpose."""


class ArgumentTypeError(AuvSymbolicError, TypeError):
    """An argument of the wrong type: a string where a number belongs, a model where an
    operating point belongs. The message names the argument, what it got and what it needs."""


class ArgumentValueError(AuvSymbolicError, ValueError):
    """An argument of the right type and a wrong value: NaN, a negative step, a count of zero."""


class ModelFileError(AuvSymbolicError, ValueError):
    """A vehicle file is missing, unreadable, or holds a bad parameter.

    The message names the file, the key and the fix.
    """


class UnknownVehicleError(ModelFileError, LookupError):
    """A vehicle name that is neither a file under ``models/`` nor a path."""


class ModelDomainError(ArgumentValueError):
    """A state or input outside the domain of the vehicle model's equations.

    Raised by ``VehicleModel.xdot`` (and ``dynamics.check_domain``) where the
    right-hand side would be NaN, infinite or meaningless: e.g. the NPS AUV II
    propeller form with the shaft turning and the surge speed u below
    1e-4 m/s, a pitch angle of 90 deg, or any point where the right-hand
    side is not finite. The message names the bound, the value and the fix;
    the bounds of each vehicle form are ``model.domain.bounds`` (documented in
    ``models/README.md``). A ``ValueError``, like every wrong argument value.
    """


class DelaySpecError(ArgumentValueError):
    """A bad :class:`StateDelay`: unknown term name, or tau not positive and finite."""


class TrimError(AuvSymbolicError):
    """A trim condition that cannot be met (or a solver that did not converge)."""


class LinearisationError(AuvSymbolicError, ValueError):
    """An operating point that does not belong to the model, or holds NaN."""


class NameSelectionError(AuvSymbolicError, KeyError):
    """An unknown state, input, disturbance or output name."""

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0]) if self.args else ""


class ShapeError(ArgumentValueError):
    """An array of the wrong shape (rows, columns, number of entries or of names)."""


class DesignError(AuvSymbolicError):
    """The law cannot be designed: a singular equation, an unstabilisable pair, ..."""


class SimulationError(AuvSymbolicError):
    """A simulation that diverged or was set up wrongly.

    Attributes
    ----------
    t : float or None
        Time (s) at which the run failed, when it failed while running.
    x : ndarray or None
        State at that time.
    trajectory : Trajectory or None
        The trajectory computed up to the failure.
    """

    def __init__(self, message: str, *, t=None, x=None, trajectory=None):
        super().__init__(message)
        self.t = t
        self.x = x
        self.trajectory = trajectory


class OutputError(AuvSymbolicError, OSError):
    """An output directory or file that cannot be written."""
