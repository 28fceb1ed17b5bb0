"""Errors of the evaluation toolkit: one line each, naming the file or field and the problem."""

from __future__ import annotations

from arti3d.errors import InputError

__all__ = ["EvalInputError"]


class EvalInputError(InputError):
    """A prediction or ground-truth file cannot be evaluated (malformed, or refers to missing clips/frames)."""
