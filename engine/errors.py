"""Engine exceptions. The web layer maps each class to one status code (app/errors.py)."""
from __future__ import annotations


class EngineError(Exception):
    """Base of every error the engine raises on purpose."""


class InputError(EngineError):
    """Bad input: names the field and the rule it broke (one or several)."""

    def __init__(self, problems: list[tuple[str, str]] | tuple[str, str]):
        if isinstance(problems, tuple):
            problems = [problems]
        self.problems = [(str(f), str(r)) for f, r in problems]
        super().__init__("; ".join(f"{f}: {r}" if f else r for f, r in self.problems))

    @property
    def field(self) -> str:
        return self.problems[0][0]


class TooLarge(InputError):
    """Input over a size limit (a 413): names the field, the limit and the size given."""


class SpecError(InputError):
    """A landscape spec that cannot be generated."""


class GridError(InputError):
    """An ESRI ASCII grid that cannot be read or does not fit."""


class NotFoundError(EngineError):
    """A landscape, region, scenario or layer that does not exist; ``field`` names which."""

    def __init__(self, message: str, field: str = ""):
        super().__init__(message)
        self.field = field
        self.problems = [(field, message)] if field else []


class RenderUnavailable(EngineError):
    """The OpenGL context cannot start on this machine (missing EGL / Mesa)."""


class Busy(EngineError):
    """A render or generation did not finish in time; it goes on, so a retry is likely a hit."""

    def __init__(self, message: str, retry_after_s: int = 5):
        super().__init__(message)
        self.retry_after_s = retry_after_s
