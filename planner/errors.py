"""Exceptions raised by the planner."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FieldError:
    """One invalid field: a dotted path such as ``obstacles.0.radius`` and what is wrong."""

    field: str
    message: str


class InvalidProblem(ValueError):
    """A problem, plan or rollout request that cannot be planned as given.

    ``str(exc)`` names every bad field; :attr:`errors` lists them one by one.
    """

    def __init__(self, errors: list[FieldError] | FieldError) -> None:
        self.errors: list[FieldError] = [errors] if isinstance(errors, FieldError) else list(errors)
        super().__init__("; ".join(f"{e.field}: {e.message}" for e in self.errors))

    @property
    def field(self) -> str:
        """The first bad field."""
        return self.errors[0].field


def raise_if_any(errors: list[FieldError]) -> None:
    """Raise :class:`InvalidProblem` listing ``errors``, if there are any."""
    if errors:
        raise InvalidProblem(errors)
