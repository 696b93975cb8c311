"""Choose variants by name: a tiny registry with an error that lists the valid names."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from wamopt.errors import UnknownNameError

T = TypeVar("T")

__all__ = ["Registry"]


class Registry(Generic[T]):
    """A name → object mapping for one kind of variant.

    Parameters
    ----------
    argument : str
        The argument name users pass the variant name in; used in error messages.
    """

    def __init__(self, argument: str) -> None:
        self.argument = argument
        self._items: dict[str, T] = {}

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator registering ``obj`` under ``name``."""

        def deco(obj: T) -> T:
            if name in self._items:
                raise KeyError(f"{self.argument}: {name!r} registered twice")
            self._items[name] = obj
            return obj

        return deco

    def get(self, name: str) -> T:
        """The object registered as ``name``; :class:`UnknownNameError` otherwise."""
        try:
            return self._items[name]
        except (KeyError, TypeError):
            raise UnknownNameError(self.argument, name, self._items) from None

    def check(self, name: str) -> str:
        """Validate ``name`` and return it."""
        self.get(name)
        return name

    def names(self) -> tuple[str, ...]:
        return tuple(self._items)

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items
