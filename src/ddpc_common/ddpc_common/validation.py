"""Small checks the pure blocks share, each raising the caller's own error type with a clear message."""

from __future__ import annotations


def check_choice(name: str, value, choices, error: type[Exception]) -> None:
    """``value`` must be one of ``choices``: else ``error('name=value is invalid: valid values are ...')``."""
    if value not in choices:
        raise error(f"{name}={value!r} is invalid: valid values are {tuple(choices)}")
