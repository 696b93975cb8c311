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

    def unregister(self, name: str) -> T:
        """Remove ``name`` (a plug-in that is unloaded, a test's temporary variant) and
        return its object; :class:`UnknownNameError` if it is not registered."""
        obj = self.get(name)
        del self._items[name]
        return obj

    def get(self, name: str, argument: str | None = None) -> T:
        """The object registered as ``name``; otherwise an :class:`UnknownNameError`
        naming ``argument`` (default: the registry's own argument name)."""
        try:
            return self._items[name]
        except (KeyError, TypeError):
            raise UnknownNameError(argument or self.argument, name, self._items) from None

    def check(self, name: str, argument: str | None = None) -> str:
        """Validate ``name`` and return it; errors name ``argument`` — the caller's name of
        the value, e.g. ``"downsample"`` for the registry of ``downsample(method=...)``."""
        self.get(name, argument)
        return name

    def names(self) -> tuple[str, ...]:
        return tuple(self._items)

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items
