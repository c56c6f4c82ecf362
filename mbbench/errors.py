"""Exceptions that carry a user-facing message.

The CLI prints an :class:`MbbenchError` as one line and exits non-zero; anything else is a bug
and keeps its traceback.
"""


class MbbenchError(Exception):
    """A mistake in the input (a file, a field, an option), described for the user."""


class DataValidationError(MbbenchError, ValueError):
    """A dataset's arrays are inconsistent; the message names the field."""
