"""Read-only results (internal; standard library and numpy only).

Every result dataclass is ``frozen=True`` and calls :func:`freeze` at the end of its
construction: its ndarray fields become read-only *views* (the caller's array and its flags
are left alone) and its dict fields become :class:`types.MappingProxyType` of a copy, with the
same treatment applied inside (dicts of dicts, tuples of arrays). Nested result dataclasses
freeze themselves.

A ``MappingProxyType`` does not pickle, and an unpickled array is writeable again:
:class:`Frozen` (a mixin that supplies ``__post_init__``, ``__getstate__`` and
``__setstate__``) pickles the state with plain dicts (:func:`thaw`) and freezes it again when
it is restored, so results still travel to worker processes and back.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from types import MappingProxyType

import numpy as np

__all__ = ["freeze", "frozen_value", "thaw", "Frozen"]


#: field values that are immutable as they are (most of a result's fields)
_IMMUTABLE = (float, int, str, bool, type(None), np.float64)


def frozen_value(v):
    """``v`` read-only: an ndarray as a read-only view (itself when already read-only), a
    dict (or mapping proxy) as a mapping proxy of a copy with frozen values, a tuple with
    frozen items; anything else as it is."""
    if type(v) in _IMMUTABLE:
        return v
    if isinstance(v, np.ndarray):
        if not v.flags.writeable:
            return v
        w = v.view()
        w.setflags(write=False)
        return w
    if isinstance(v, dict | MappingProxyType):
        return MappingProxyType({k: frozen_value(x) for k, x in v.items()})
    if type(v) is tuple:
        try:
            hash(v)          # hashable: no array, dict or list inside, nothing to freeze
            return v
        except TypeError:
            pass
        new = tuple(frozen_value(x) for x in v)
        return v if all(a is b for a, b in zip(new, v, strict=True)) else new
    return v


def freeze(obj, *, skip: tuple[str, ...] = ()) -> None:
    """Make the fields of the (frozen) dataclass instance ``obj`` read-only in place (see
    :func:`frozen_value`), except those named in ``skip`` (e.g. an internal cache).

    A lazily built ``control.StateSpace`` field (:func:`~smartbeam.systems._ss.
    lazy_statespace`) holds a recipe, which freezes itself; the built system's arrays are
    made read-only when it is built.
    """
    d = obj.__dict__
    for name in _field_names(type(obj)):
        if name in skip:
            continue
        key = name if name in d else f"_{name}_recipe"
        if key not in d:
            continue
        v = d[key]
        new = frozen_value(v)
        if new is not v:
            d[key] = new          # what object.__setattr__ does, without the descriptor


@cache
def _field_names(cls) -> tuple[str, ...]:
    """The field names of the dataclass ``cls`` (``dataclasses.fields`` builds its tuple
    anew on every call; results are frozen by the thousand in a mu sweep)."""
    return tuple(f.name for f in dataclasses.fields(cls))


def thaw(v):
    """``v`` with every mapping proxy (also inside dicts and tuples) as a plain dict: the
    picklable form of a frozen state."""
    if isinstance(v, dict | MappingProxyType):
        return {k: thaw(x) for k, x in v.items()}
    if type(v) is tuple:
        return tuple(thaw(x) for x in v)
    return v


class Frozen:
    """Mixin of a frozen result dataclass: freezes it after ``__init__`` and pickles it
    (mapping proxies as dicts, frozen again on unpickling)."""

    _freeze_skip: tuple[str, ...] = ()

    def __post_init__(self):
        freeze(self, skip=self._freeze_skip)

    def __getstate__(self):
        return thaw(self.__dict__)

    def __setstate__(self, state):
        self.__dict__.update(state)
        freeze(self, skip=self._freeze_skip)
