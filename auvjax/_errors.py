"""The user-error type: a ``ValueError`` whose one-line message names the field."""

from __future__ import annotations

__all__ = ["ConfigError"]


class ConfigError(ValueError):
    """Invalid input (configuration, options, arguments); the message names the field
    (``section.key``) and the value. The command line prints it as one line and exits
    with status 2."""
