"""The library's own input-error type.

Every validation layer (robot files, batch manifests, certificates, job
options, output paths) raises :class:`InputError` or a subclass with a
one-line message that names the offending field. The CLI maps it to exit
status 2; library code never prints and never imports the CLI.
"""
from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input from the user: one line naming the field, exit status 2 at the CLI."""
