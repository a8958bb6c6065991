"""One exception root for the project; messages name the bad value and the valid options."""

from __future__ import annotations

from collections.abc import Iterable


class HommiError(Exception):
    """Root of every error raised by this project."""


class ConfigError(HommiError):
    """A configuration file, field or environment override is invalid."""


class DecodeError(HommiError):
    """A message on the wire could not be decoded or failed validation.

    ``field`` names the offending field (dotted path) when known.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message if field is None else f"{field}: {message}")
        self.field = field


class ModelError(HommiError):
    """The robot model (MJCF) lacks a name the code depends on, or cannot be loaded."""


class SafetyViolation(HommiError):
    """An output failed a limit check and was not forwarded."""


class PolicyError(HommiError):
    """The policy backend failed or returned an invalid chunk."""


class TopicTimeout(HommiError):
    """An expected message did not arrive in time."""


def options(valid: Iterable[object]) -> str:
    """Format valid options for an error message: ``'a', 'b', 'c'``."""
    return ", ".join(repr(v) for v in sorted(valid, key=str))
