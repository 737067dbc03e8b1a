"""Exceptions of the runtime.

Every error a user can cause names where it comes from: a scene error names the
dotted key of the scene file (``plate.mesh``, ``load.0.value``), a solve error
names the step that failed. ``str(error)`` is always a single line, so the
command line can print it as is.
"""

from __future__ import annotations

__all__ = ["OutputError", "PiezoError", "SceneError", "SolveError"]


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


class PiezoError(Exception):
    """Base class of all errors raised by piezoancf."""


class SceneError(PiezoError):
    """Bad input in a scene: ``"<key>: <what is wrong>; allowed: <what is allowed>"``.

    Attributes:
        key: dotted path of the offending entry, e.g. ``"load.0.value"``,
            ``"plate.mesh"``; for a file-level problem the file's path.
        message: what is wrong (one line).
        allowed: what would be accepted, or ``None`` when that is obvious.
    """

    def __init__(self, key: str, message: str, allowed: str | None = None) -> None:
        self.key = str(key)
        self.message = _one_line(message)
        self.allowed = None if allowed is None else _one_line(allowed)
        super().__init__(self.key, self.message, self.allowed)

    def __str__(self) -> str:
        text = f"{self.key}: {self.message}"
        if self.allowed:
            text += f"; allowed: {self.allowed}"
        return text


class SolveError(PiezoError):
    """A failed solve: ``"<step>: <what went wrong>"``.

    Attributes:
        step: the step that failed, e.g. ``"static load step 3/10, Newton"``.
        message: what went wrong (one line).
    """

    def __init__(self, step: str, message: str) -> None:
        self.step = str(step)
        self.message = _one_line(message)
        super().__init__(self.step, self.message)

    def __str__(self) -> str:
        return f"{self.step}: {self.message}"


class OutputError(PiezoError):
    """The output folder or a file in it cannot be used: locked by another run, holding a
    run that did not finish, a full disk, a read-only folder, a file where a folder must be
    (or the reverse). ``str(error)`` names the path and the reason, on one line."""
