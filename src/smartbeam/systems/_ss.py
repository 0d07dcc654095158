"""Conversions between user-facing systems and plain arrays (internal).

Every public function that takes a system accepts a :class:`~smartbeam.GeneralizedPlant`, a
``control.StateSpace`` (or anything with ``A, B, C, D`` attributes), or a tuple
``(A, B, C, D)``. Internals work on plain float arrays.

Result fields documented as ``control.StateSpace`` (``GeneralizedPlant.sys``, ``H2Result.K``,
...) are built on first access: the dataclass holds a :class:`SystemRecipe` (arrays and signal
names) and :func:`lazy_statespace` installs a :class:`LazyStateSpace` descriptor that builds
the ``control.StateSpace`` once, so that only a user who touches the field pays for importing
python-control. Internal code reads the recipe with :func:`held_system` (or through
:func:`as_arrays`, which does so) and never builds it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._frozen import Frozen, thaw
from ..errors import AssumptionError, ConfigError

__all__ = ["StateSpaceArrays", "SystemRecipe", "TransferRecipe", "LazyStateSpace",
           "lazy_statespace", "held_system", "recipe", "transfer_recipe", "as_arrays",
           "partition", "to_statespace"]


@dataclass(frozen=True, eq=False)
class StateSpaceArrays:
    """A continuous-time state-space realization as plain arrays."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def nstates(self) -> int:
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        return self.B.shape[1]

    @property
    def noutputs(self) -> int:
        return self.C.shape[0]


def _default_labels(given, prefix: str, n: int) -> list[str]:
    return list(given) if given is not None else [f"{prefix}[{i}]" for i in range(n)]


@dataclass(frozen=True, eq=False)
class SystemRecipe(StateSpaceArrays, Frozen):
    """Arrays (read-only) and signal names of a ``control.StateSpace`` that is not built yet.

    ``input_labels``, ``output_labels`` and ``state_labels`` are those the built system has
    (python-control's defaults ``u[i]``, ``y[i]``, ``x[i]`` for names not given).
    """

    inputs: tuple | None = None
    outputs: tuple | None = None
    states: tuple | None = None
    name: str | None = None

    @property
    def input_labels(self) -> list[str]:
        return _default_labels(self.inputs, "u", self.ninputs)

    @property
    def output_labels(self) -> list[str]:
        return _default_labels(self.outputs, "y", self.noutputs)

    @property
    def state_labels(self) -> list[str]:
        return _default_labels(self.states, "x", self.nstates)

    def statespace(self):
        """The ``control.StateSpace`` (a new one at each call)."""
        return to_statespace(self.A, self.B, self.C, self.D, inputs=self.inputs,
                             outputs=self.outputs, states=self.states, name=self.name)

    build = statespace


@dataclass(frozen=True, eq=False)
class TransferRecipe(StateSpaceArrays, Frozen):
    """A SISO ``control.TransferFunction`` that is not built yet: its coefficients (highest
    power first) and, for internal use, a balanced controllable-form realization (A, B, C, D)
    of the same transfer function (from :func:`transfer_recipe`)."""

    numerator: tuple = ()
    denominator: tuple = ()

    def build(self):
        """The ``control.TransferFunction`` (a new one at each call)."""
        import control

        return control.tf(list(self.numerator), list(self.denominator))


def recipe(A, B, C, D, inputs=None, outputs=None, states=None, name=None) -> SystemRecipe:
    """A :class:`SystemRecipe` of float arrays (the arguments of :func:`to_statespace`)."""
    A, B, C, D = (np.asarray(m, dtype=float) for m in (A, B, C, D))
    return SystemRecipe(A, B, C, D, None if inputs is None else tuple(inputs),
                        None if outputs is None else tuple(outputs),
                        None if states is None else tuple(states), name)


#: what a lazy field may hold instead of its built python-control object
_RECIPES = (SystemRecipe, TransferRecipe)


def transfer_recipe(num, den) -> TransferRecipe:
    """A :class:`TransferRecipe` of the proper SISO transfer function ``num(s) / den(s)``
    (coefficients highest power first).

    The realization is the controllable canonical form of the monic denominator, balanced by
    a diagonal similarity (:func:`scipy.linalg.matrix_balance`), so that coefficients of
    very different size (a pole at 1e-4 rad/s next to one at 70) stay well scaled.

    Examples
    --------
    >>> import numpy as np
    >>> w = transfer_recipe([1.0, 2.0, 10.0], [1.0, 70.0, 0.01])
    >>> s = 2j
    >>> G = w.C @ np.linalg.solve(s * np.eye(2) - w.A, w.B) + w.D
    >>> bool(np.isclose(G[0, 0], (s**2 + 2 * s + 10) / (s**2 + 70 * s + 0.01)))
    True
    """
    from scipy.linalg import matrix_balance

    num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if den.size == 0:
        raise ConfigError("den", "0", "the denominator must not be zero")
    if num.size > den.size:
        raise ConfigError("num", num.tolist(), "the transfer function must be proper "
                          "(numerator degree at most the denominator's)")
    n = den.size - 1
    a = den / den[0]
    b = np.concatenate([np.zeros(den.size - num.size), num / den[0]])
    coeffs = (tuple(num.tolist()), tuple(den.tolist()))
    if n == 0:                                   # a static gain
        return TransferRecipe(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)),
                              np.array([[b[0]]]), *coeffs)
    A = np.zeros((n, n))
    A[0] = -a[1:]
    A[1:, :-1] = np.eye(n - 1)
    _, (scale, _) = matrix_balance(A, permute=False, separate=True)   # T = diag(scale)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0 / scale[0]
    C = (b[1:] - b[0] * a[1:])[None, :] * scale[None, :]
    return TransferRecipe(A * (1.0 / scale)[:, None] * scale[None, :], B, C,
                          np.array([[b[0]]]), *coeffs)


class LazyStateSpace:
    """Data descriptor of a dataclass field that is a ``control.StateSpace`` built on first
    access from the :class:`SystemRecipe` stored in it (installed by :func:`lazy_statespace`).

    The value given to ``__init__`` (a recipe, or an already built system) is kept in the
    instance ``__dict__`` under ``_<name>_recipe``; the built system is cached under
    ``<name>``, so a second access returns the same object and :func:`~smartbeam.
    _summary_repr.peek` sees whether it is built.
    """

    def __init__(self, name: str):
        self.name = name
        self.slot = f"_{name}_recipe"

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        d = obj.__dict__
        try:
            return d[self.name]
        except KeyError:
            pass
        try:
            held = d[self.slot]
        except KeyError:
            raise AttributeError(self.name) from None
        if isinstance(held, _RECIPES):
            built = _read_only(held.build())
        elif isinstance(held, StateSpaceArrays):
            built = _read_only(to_statespace(held.A, held.B, held.C, held.D))
        else:
            built = held
        return d.setdefault(self.name, built)      # one object even if two threads race

    def __set__(self, obj, value):
        d = obj.__dict__
        d.pop(self.name, None)
        d[self.slot] = value


def _read_only(sys):
    """``sys`` (a ``control.StateSpace`` built here) with read-only A, B, C, D arrays."""
    for k in "ABCD":
        m = getattr(sys, k, None)
        if isinstance(m, np.ndarray):
            m.setflags(write=False)
    return sys


def _getstate(self):
    """Pickle the recipes, not the built (unpicklable) ``control.StateSpace`` objects (and
    mapping proxies as dicts: :func:`~smartbeam._frozen.thaw`)."""
    d = thaw(self.__dict__)
    for name in type(self)._lazy_fields:
        if f"_{name}_recipe" in d and isinstance(d[f"_{name}_recipe"], _RECIPES):
            d.pop(name, None)
    return d


def lazy_statespace(*names: str, system: str | None = None):
    """Class decorator (put it above ``@dataclass``): make the fields ``names`` lazily built
    ``control.StateSpace`` objects (see :class:`LazyStateSpace`).

    ``system`` names the field that :func:`as_arrays` takes as "the" system of an instance
    (``"sys"`` of a plant, ``"K"`` of a synthesis result).
    """
    def deco(cls):
        for n in names:
            setattr(cls, n, LazyStateSpace(n))
        cls._lazy_fields = tuple(getattr(cls, "_lazy_fields", ())) + tuple(names)
        cls._system_field = system
        if "__getstate__" not in cls.__dict__:
            cls.__getstate__ = _getstate
        return cls
    return deco


def held_system(obj, name: str):
    """The recipe (or system) held in the lazy field ``name`` of ``obj``, without building
    it; ``getattr(obj, name)`` for a plain attribute."""
    if isinstance(getattr(type(obj), name, None), LazyStateSpace):
        d = obj.__dict__
        held = d.get(f"_{name}_recipe")
        return held if held is not None else d.get(name)
    return getattr(obj, name)


def system_of(sys):
    """The state-space object (or recipe) of a GeneralizedPlant, UncertainPlant, H2Result or
    HinfResult (its controller), without building it; else ``sys`` itself."""
    field = getattr(type(sys), "_system_field", None)
    if field is not None:
        return held_system(sys, field)
    inner = getattr(sys, "sys", None)
    return inner if inner is not None and hasattr(inner, "A") else sys


def as_arrays(sys, name: str = "sys") -> StateSpaceArrays:
    """Return ``sys`` as float arrays, checked for shape consistency and finiteness.

    Raises
    ------
    AssumptionError
        If ``sys`` is discrete-time, or has NaN/inf entries.
    ConfigError
        If the matrices have inconsistent shapes.
    """
    s = system_of(sys)
    if isinstance(s, tuple | list) and len(s) == 4:
        A, B, C, D = s
    elif all(hasattr(s, k) for k in "ABCD"):
        dt = getattr(s, "dt", 0)
        if dt not in (0, None):
            raise AssumptionError(f"{name} is discrete-time (dt={dt}); a continuous-time "
                                  "system is required")
        A, B, C, D = s.A, s.B, s.C, s.D
    else:
        raise ConfigError(name, type(s).__name__,
                          "expected a GeneralizedPlant, a control.StateSpace or (A, B, C, D)")
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    n = A.shape[0]
    if A.shape != (n, n):
        raise ConfigError(f"{name}.A", A.shape, "must be square")
    if n == 0:
        B = B.reshape(0, D.shape[1])
        C = C.reshape(D.shape[0], 0)
    if B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
        raise ConfigError(name, (A.shape, B.shape, C.shape, D.shape),
                          "inconsistent shapes of A, B, C, D")
    for k, m in zip("ABCD", (A, B, C, D), strict=True):
        if not np.all(np.isfinite(m)):
            raise AssumptionError(f"{name}.{k} has NaN or infinite entries")
    return StateSpaceArrays(A, B, C, D)


def partition(sys, nmeas: int | None, ncon: int | None, name: str = "P"):
    """Split a generalized plant into its w/u and z/y parts.

    ``nmeas`` and ``ncon`` default to a GeneralizedPlant's ``ny`` and ``nu``.

    Returns
    -------
    arrays : StateSpaceArrays
    (A, B1, B2, C1, C2, D11, D12, D21, D22) : tuple of ndarray
    """
    if nmeas is None:
        nmeas = getattr(sys, "ny", None)
    if ncon is None:
        ncon = getattr(sys, "nu", None)
    if nmeas is None or ncon is None:
        raise ConfigError("nmeas/ncon", (nmeas, ncon),
                          "give the numbers of measurements and controls for a plain "
                          "StateSpace (a GeneralizedPlant carries them)")
    s = as_arrays(sys, name)
    nm, nc = int(nmeas), int(ncon)
    if not (0 < nm < s.noutputs + 1) or nm != nmeas:
        raise ConfigError("nmeas", nmeas, f"must be an integer in 1..{s.noutputs} "
                          f"(the plant has {s.noutputs} outputs)")
    if not (0 < nc < s.ninputs + 1) or nc != ncon:
        raise ConfigError("ncon", ncon, f"must be an integer in 1..{s.ninputs} "
                          f"(the plant has {s.ninputs} inputs)")
    nw, nz = s.ninputs - nc, s.noutputs - nm
    B1, B2 = s.B[:, :nw], s.B[:, nw:]
    C1, C2 = s.C[:nz], s.C[nz:]
    D11, D12 = s.D[:nz, :nw], s.D[:nz, nw:]
    D21, D22 = s.D[nz:, :nw], s.D[nz:, nw:]
    return s, (s.A, B1, B2, C1, C2, D11, D12, D21, D22)


def to_statespace(A, B, C, D, inputs=None, outputs=None, states=None, name=None):
    """Build a ``control.StateSpace`` (imported lazily) without python-control's
    minimal-realization or name-checking surprises."""
    import control

    kw = {}
    if inputs is not None:
        kw["inputs"] = list(inputs)
    if outputs is not None:
        kw["outputs"] = list(outputs)
    if states is not None:
        kw["states"] = list(states)
    if name is not None:
        kw["name"] = name
    return control.ss(np.asarray(A, float), np.asarray(B, float), np.asarray(C, float),
                      np.asarray(D, float), **kw)
