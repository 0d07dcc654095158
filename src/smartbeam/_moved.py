"""Old import paths of moved names and old names of renamed attributes, kept for one release
with a ``DeprecationWarning``.

A shim module ends with ``__getattr__ = moved(__name__, {"name": "new.module", ...})``: the
first access of a moved name warns and returns the object from its new home. The new module is
imported by name on that access (:func:`importlib.import_module`), so a shim adds no import
edge between the layers (docs/architecture.md).
"""

from __future__ import annotations

import importlib
import warnings

__all__ = ["moved", "renamed"]


def moved(old: str, homes: dict[str, str]):
    """A module ``__getattr__`` serving ``homes`` (name -> new module) from module ``old``."""

    def __getattr__(name: str):
        try:
            home = homes[name]
        except KeyError:
            raise AttributeError(f"module {old!r} has no attribute {name!r}") from None
        warnings.warn(f"{old}.{name} moved to {home}.{name}; the old path will be removed in "
                      "the next release", DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(home), name)

    return __getattr__


def renamed(new: str, old: str) -> property:
    """A read-only property ``old`` of a class that warns and returns its attribute ``new``
    (e.g. a renamed field of a frozen dataclass: ``mu_upper = renamed("upper", "mu_upper")``).
    """

    def get(self):
        warnings.warn(f"{type(self).__name__}.{old} is deprecated, use .{new}; the old name "
                      "will be removed in the next release", DeprecationWarning, stacklevel=2)
        return getattr(self, new)

    get.__name__ = old
    return property(get, doc=f"Deprecated alias of :attr:`{new}`.")
