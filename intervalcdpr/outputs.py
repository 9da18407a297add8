"""Output paths, validated before any computation (the validation layer for files we write).

A run that would fail only at its end, after minutes of work, because its
picture has an unknown extension or its folder does not exist, fails at once
instead, with an :class:`~intervalcdpr.errors.InputError` naming the option.
Nothing is created here: the writers create their files atomically later
(:mod:`intervalcdpr.atomic`).
"""
from __future__ import annotations

import os
from typing import Iterable

from .errors import InputError

__all__ = ["PICTURE_SUFFIXES", "check_output_file", "check_output_dir", "check_distinct"]

#: picture formats that the plotting helpers write (matplotlib's Agg, PDF, SVG and PS backends)
PICTURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".tif", ".tiff", ".eps", ".ps", ".webp")


def _parent_ok(path: str, option: str) -> None:
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        what = "is not a directory" if os.path.exists(parent) else "does not exist"
        raise InputError(f"{option}: cannot write {path}: the folder {parent} {what}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{option}: cannot write {path}: the folder {parent} is not writable")


def check_output_file(path: str, option: str, suffixes: Iterable[str] | None = None) -> None:
    """``path`` can be written as a file: not an existing directory, its folder exists and is
    writable, and (with ``suffixes``) its extension is one of them (case-insensitive)."""
    if not isinstance(path, str) or not path.strip():
        raise InputError(f"{option}: expected a file name, got {path!r}")
    if "\x00" in path:
        raise InputError(f"{option}: the file name contains a NUL character")
    if os.path.isdir(path):
        raise InputError(f"{option}: {path} is a directory, not a file")
    if os.path.exists(path) and not os.path.isfile(path):
        raise InputError(f"{option}: {path} exists and is not a regular file")
    if suffixes is not None:
        suffixes = tuple(suffixes)
        ext = os.path.splitext(path)[1].lower()
        if ext not in suffixes:
            raise InputError(f"{option}: {path}: unsupported extension {ext or '(none)'!r} "
                             f"(use one of {', '.join(suffixes)})")
    _parent_ok(path, option)


def check_output_dir(path: str, option: str) -> None:
    """``path`` is an existing directory, or can be created as one (its folder exists, writable)."""
    if not isinstance(path, str) or not path.strip():
        raise InputError(f"{option}: expected a folder name, got {path!r}")
    if "\x00" in path:
        raise InputError(f"{option}: the folder name contains a NUL character")
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise InputError(f"{option}: {path} exists and is not a directory")
        if not os.access(path, os.W_OK | os.X_OK):
            raise InputError(f"{option}: {path} is not writable")
        return
    _parent_ok(path, option)


def check_distinct(named: dict[str, str]) -> None:
    """No two outputs (option -> path) are the same file."""
    seen: dict[str, str] = {}
    for option, path in named.items():
        key = os.path.realpath(path)
        if key in seen:
            raise InputError(f"{option}: {path} is also the output of {seen[key]}")
        seen[key] = option
