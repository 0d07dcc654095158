"""Old import paths of moved names, kept for one release with a ``DeprecationWarning``.

A shim module ends with ``__getattr__ = moved(__name__, {"name": "new.module", ...})``: the
first access of a moved name warns and returns the object from its new home. The new module is
imported by name on that access (:func:`importlib.import_module`), so a shim adds no import
edge between the layers (docs/architecture.md).
"""

from __future__ import annotations

import importlib
import warnings

__all__ = ["moved"]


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
