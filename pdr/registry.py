"""A registry of named extensions (heading sources, positioners) filled explicitly, on first use.

The built-in members are added by the registry's ``defaults`` function (``register_defaults`` of
the stage that owns it) the first time the registry is read, not as a side effect of importing a
module; members a user registers (``register_heading_source``, ``register_positioner``) join them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["Registry"]


class Registry(dict):
    """A ``dict`` of name -> member whose built-in members are added by ``defaults(registry)`` on first read.

    >>> r = Registry(lambda reg: reg.add("a", 1))
    >>> "a" in r, list(r), r["a"]
    (True, ['a'], 1)
    """

    def __init__(self, defaults: Callable[[Registry], None]) -> None:
        super().__init__()
        self._defaults = defaults
        self._loading = False
        self._loaded = False

    def load(self) -> Registry:
        """Add the built-in members (once); returns the registry."""
        if not self._loaded and not self._loading:
            self._loading = True
            try:
                self._defaults(self)
                self._loaded = True
            finally:
                self._loading = False
        return self

    def add(self, name: str, member: Any) -> Any:
        """Register ``member`` under ``name`` (without loading the defaults first); returns it."""
        dict.__setitem__(self, name, member)
        return member

    def __getitem__(self, name: str) -> Any:
        return dict.__getitem__(self.load(), name)

    def __contains__(self, name: object) -> bool:
        return dict.__contains__(self.load(), name)

    def __iter__(self) -> Iterator[str]:
        return dict.__iter__(self.load())

    def __len__(self) -> int:
        return dict.__len__(self.load())

    def get(self, name: str, default: Any = None) -> Any:  # noqa: D102
        return dict.get(self.load(), name, default)

    def keys(self):  # noqa: ANN201, D102
        return dict.keys(self.load())

    def values(self):  # noqa: ANN201, D102
        return dict.values(self.load())

    def items(self):  # noqa: ANN201, D102
        return dict.items(self.load())
