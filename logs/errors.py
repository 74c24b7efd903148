"""The one error type `logs` raises for problems a user can fix (a missing file, a file that is not a run log)."""


class LogError(Exception):
    """A run log cannot be written or read; the message says which file and why."""
