"""What every subcommand's flags share: value types, the ``--device`` choice, help that shows each default, and
error messages that name the flag rather than the Python field behind it.

Types raise ``argparse.ArgumentTypeError``, so a bad value is one line naming the flag, exit status 2, before
any work is done.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Mapping

from arti3d.errors import InputError

__all__ = ["DEVICE_HELP", "DefaultsHelpFormatter", "bounded_float", "bounded_int", "device", "finite_float",
           "flag_error", "positive_int"]

#: ``--device`` help, the same on every command.
DEVICE_HELP = "compute device: cpu, cuda (the current GPU) or cuda:N (GPU number N)"
_DEVICE = re.compile(r"cpu|cuda(:\d+)?")


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Appends ``(default: X)`` to an option's help unless the help already says its default, or the default is
    None or False (a flag that is off; a None default is explained in the help itself)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if ("default" in text or default is None or default is False or default is argparse.SUPPRESS
                or not action.option_strings
                or isinstance(action, argparse._HelpAction | argparse._VersionAction | argparse._CountAction)):
            return text
        shown = ",".join(str(d) for d in default) if isinstance(default, list | tuple) else default
        return f"{text} (default: {str(shown).replace('%', '%%')})"


def device(text: str) -> str:
    """argparse type of ``--device``: ``cpu``, ``cuda`` or ``cuda:N``."""
    value = text.strip()
    if _DEVICE.fullmatch(value) is None:
        raise argparse.ArgumentTypeError(f"must be cpu, cuda or cuda:N. Got {text!r}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number. Got {text!r}") from None


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1. Got {value}")
    return value


def bounded_int(low: int, high: int | None = None) -> Callable[[str], int]:
    """argparse type: a whole number in ``[low, high]`` (no upper bound when ``high`` is None)."""

    def parse(text: str) -> int:
        value = _int(text)
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"must be >= {low}. Got {value}" if high is None
                                             else f"must be in [{low}, {high}]. Got {value}")
        return value

    return parse


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number. Got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number. Got {text!r}")
    return value


def bounded_float(low: float, high: float, *, low_open: bool = False) -> Callable[[str], float]:
    """argparse type: a finite number in ``[low, high]`` (``(low, high]`` with ``low_open``)."""

    def parse(text: str) -> float:
        value = finite_float(text)
        if value < low or value > high or (low_open and value == low):
            raise argparse.ArgumentTypeError(f"must be in {'(' if low_open else '['}{low:g}, {high:g}]. Got {value:g}")
        return value

    return parse


_FIELD = re.compile(r"\b([A-Z][A-Za-z]*Config)\.([a-z_][a-z0-9_]*)")
_NAME = re.compile(r"([A-Z][A-Za-z]*Config\.)?[a-z_][a-z0-9_]*")


def flag_error(exc: Exception, flags: Mapping[str, str] | None = None) -> InputError:
    """An :class:`InputError` from a config's ``ValueError``, with ``SomeConfig.field`` replaced by its flag.

    ``flags`` maps a field name (``"hfov_deg"``) or a qualified one (``"ShotConfig.stride"``) to its flag
    (``"--fov"``), or any other phrase of the message to its flag (``"SynthConfig width/height"``: ``"--size"``); any
    other field is named ``--field-name``.
    """
    names = dict(flags or {})
    text = str(exc)
    for phrase, name in names.items():  # whole phrases first, e.g. "SynthConfig width/height" -> "--size"
        if _NAME.fullmatch(phrase) is None:
            text = text.replace(phrase, name)

    def flag(match: re.Match[str]) -> str:
        qualified, field = f"{match.group(1)}.{match.group(2)}", match.group(2)
        return names.get(qualified) or names.get(field) or "--" + field.replace("_", "-")

    return InputError(_FIELD.sub(flag, text))
