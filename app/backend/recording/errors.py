"""Exceptions of the recording package: every failure names the file and what is wrong."""

from __future__ import annotations


class RecordingError(RuntimeError):
    """A recording cannot be written or read (unwritable folder, full disk, bad file).

    The message always names the path involved and what to do about it.
    """


class RecordingMissingError(RecordingError, FileNotFoundError):
    """A recording folder, or a file it must contain, does not exist."""


class RecordingDamagedError(RecordingError):
    """A recording file exists but cannot be decoded (truncated header, wrong format ...)."""
