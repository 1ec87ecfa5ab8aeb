"""Errors raised for bad user input: config files, data files, CLI arguments.

The CLI turns :class:`HisloInputError` into a message on stderr and exit code 2, so every
message must stand on its own: what was given, where (file, line, column or config key), and
what was expected.
"""

from __future__ import annotations


class HisloInputError(ValueError):
    """A config value, data file or argument that cannot be used as given."""
