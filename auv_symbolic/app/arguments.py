"""Command-line argument types shared by the command modules (:mod:`auv_symbolic.cli`)
and the benchmarks (:mod:`auv_symbolic.bench`), so neither imports the other for them.

Only the standard library: the command line's ``--help`` stays cheap.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings


def name_list(values) -> list[str] | None:
    """``--states w q`` or ``--states w,q`` -> ``['w', 'q']``; None when not given.

    Examples
    --------
    >>> name_list(["w,q", "theta"])
    ['w', 'q', 'theta']
    """
    if not values:
        return None
    out: list[str] = []
    for v in values:
        out.extend(s for s in str(v).replace(",", " ").split() if s)
    return out


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (else ``argparse.ArgumentTypeError``, which argparse reports).

    Examples
    --------
    >>> positive_int("12")
    12
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def show_progress(args) -> bool:
    """Progress bars for a command: on unless ``--quiet``, and only when stderr is a terminal
    (a log file or a pipe gets no carriage returns)."""
    stream = sys.stderr
    return not getattr(args, "quiet", False) and bool(getattr(stream, "isatty", lambda: False)())


@contextlib.contextmanager
def messages_beside_progress_bars():
    """While the block runs, warnings are written with ``tqdm.write`` (above the bars, not onto
    their line), and an error leaving the block first closes the bars, so its message starts
    on a line of its own.

    Examples
    --------
    >>> with messages_beside_progress_bars():
    ...     pass
    """
    from tqdm import tqdm

    def show(message, category, filename, lineno, file=None, line=None):
        tqdm.write(warnings.formatwarning(message, category, filename, lineno, line).rstrip(), file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        try:
            yield
        except BaseException:
            for bar in list(getattr(tqdm, "_instances", ())):
                bar.close()
            raise


def add_case_options(parser, speed: bool = True, depth: bool = True, tau: bool = True) -> None:
    """``--speed``, ``--depth``, ``--tau``, ``--delay-terms``: the same names, meanings and
    per-vehicle defaults in every command (``CaseConfig.for_vehicle``)."""
    from ..dynamics.model import DELAY_TERMS  # the names the model knows (imports CasADi)

    if speed:
        parser.add_argument("--speed", type=float, default=None,
                            help="speed through the water (m/s), > 0; default per vehicle")
    if depth:
        parser.add_argument("--depth", type=float, default=None,
                            help="trim depth z_d (m, positive down); default per vehicle")
    if tau:
        parser.add_argument("--tau", type=float, default=None,
                            help="state delay (s), > 0, of the --delay-terms; default per vehicle")
    parser.add_argument("--delay-terms", nargs="+", default=None, metavar="TERM",
                        help=f"term groups evaluated at x(t - tau), space or comma separated, any of "
                             f"{', '.join(DELAY_TERMS)} (default: hydrodynamics)")


class HelpFormatter(argparse.HelpFormatter):
    """``--help`` with every default shown: ``(default: X)`` after each option that has one
    (not for flags, nor for options whose default depends on the vehicle: their help says so
    and :class:`VehicleHelpFormatter` lists them). A text of several lines keeps its lines;
    a one-line text is wrapped."""

    def _fill_text(self, text, width, indent):
        if "\n" in text:
            return "\n".join(indent + line for line in text.splitlines())
        return super()._fill_text(text, width, indent)

    def _get_help_string(self, action):
        text = action.help or ""
        if ("%(default)" in text or action.default in (None, False, argparse.SUPPRESS)
                or not (action.option_strings or action.nargs in ("?", "*"))):
            return text
        default = action.default
        shown = " ".join(str(v) for v in default) if isinstance(default, (list, tuple)) else "%(default)s"
        return f"{text} (default: {shown})"


class VehicleHelpFormatter(HelpFormatter):
    """:class:`HelpFormatter` that ends the help with the per-vehicle defaults
    (:func:`vehicle_defaults_text`; the design-case module is imported only for ``--help``)."""

    def format_help(self):
        self.add_text(vehicle_defaults_text())
        return super().format_help()


#: the case fields a command's per-vehicle defaults come from, with their units
_VEHICLE_FIELDS = (("speed", "m/s"), ("depth", "m"), ("tau", "s"), ("delay_terms", ""), ("hs", "m"), ("tp", "s"))


def vehicle_defaults_text() -> str:
    """The per-vehicle defaults of ``CaseConfig.for_vehicle``, one line per vehicle file."""
    from .case import CaseConfig
    from ..vehicle import available_vehicles

    lines = ["per-vehicle defaults (CaseConfig.for_vehicle; a value given on the command line wins):"]
    for name in available_vehicles():
        case = CaseConfig.for_vehicle(name)
        parts = []
        for field, unit in _VEHICLE_FIELDS:
            value = getattr(case, field)
            parts.append(f"{field} {','.join(value) if isinstance(value, tuple) else f'{value:g}'}"
                         + (f" {unit}" if unit else ""))
        lines.append(f"  {name}: " + ", ".join(parts))
    lines.append("  a vehicle file of your own: those of remus100 if its name contains 'remus', else of nps_auv2")
    return "\n".join(lines)


def vehicle_default(args, field: str, vehicle: str | None = None):
    """``args.<field>`` if it was given, else the vehicle's case default (``CaseConfig.for_vehicle``).

    Examples
    --------
    >>> vehicle_default(argparse.Namespace(tau=None, vehicle="remus100"), "tau")
    0.1
    """
    value = getattr(args, field, None)
    if value is not None:
        return value
    from .case import CaseConfig

    return getattr(CaseConfig.for_vehicle(vehicle or args.vehicle), field)


def checked_case_config(vehicle: str, delay_terms, **fields):
    """The ``CaseConfig`` of a command's options (``CaseConfig.for_vehicle``: a None field takes
    the vehicle's default), checked before any work: an unknown vehicle or a bad delay fails here,
    before a file exists.

    Parameters
    ----------
    vehicle : str
        ``--vehicle``: a name under ``models/`` or a TOML path.
    delay_terms : sequence of str or None
        ``--delay-terms`` as given (space or comma separated); None for the vehicle's default.
    **fields
        Further ``CaseConfig.for_vehicle`` fields (``speed``, ``depth``, ``tau``, ``hs``, ``tp``,
        ``t_end``), None for the vehicle's default.

    Examples
    --------
    >>> checked_case_config("remus100", None, tau=None).tau
    0.1
    """
    from ..dynamics.model import StateDelay
    from ..vehicle import load_vehicle
    from .case import CaseConfig

    terms = name_list(delay_terms)
    config = CaseConfig.for_vehicle(vehicle, delay_terms=tuple(terms) if terms else None, **fields)
    load_vehicle(config.vehicle)
    StateDelay(tau=config.tau, terms=tuple(config.delay_terms))
    return config
