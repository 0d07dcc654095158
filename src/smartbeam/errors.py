"""Exceptions raised by smartbeam.

Every error says what is wrong in the user's terms and, where it helps, what to do.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

__all__ = [
    "SmartBeamError",
    "ConfigError",
    "AssumptionError",
    "InfeasibleError",
    "ConvergenceError",
    "Failure",
    "NO_VALUE",
]


class SmartBeamError(Exception):
    """Base class of every error raised on purpose by smartbeam.

    ``fields`` holds the error's structured values (those of its subclass, e.g. ``gamma``
    of an :class:`InfeasibleError`), so that code never parses the message.
    """

    _field_names: tuple[str, ...] = ()

    @property
    def fields(self) -> MappingProxyType:
        """The structured values of this error (read-only mapping, name -> value)."""
        return MappingProxyType({k: getattr(self, k, None) for k in self._field_names})

    def __reduce__(self):
        # the subclasses' __init__ take their fields, not the message: rebuild without it (an
        # error raised in a worker process, a Dask task, must unpickle in the caller)
        return (_restore, (type(self), self.args, dict(self.__dict__)))


def _restore(cls, args, state):
    e = cls.__new__(cls)
    Exception.__init__(e, *args)
    e.__dict__.update(state)
    return e


class _NoValue:
    """The ``value`` of a ConfigError about a field itself (a path that does not exist, a
    field that is missing), printed as ``field: reason``."""

    def __repr__(self) -> str:
        return "NO_VALUE"

    def __reduce__(self):
        return "NO_VALUE"             # unpickles as the module's one instance


NO_VALUE = _NoValue()


class ConfigError(SmartBeamError, ValueError):
    """A specification or configuration value is invalid.

    Parameters
    ----------
    field : str
        Dotted path of the offending field, e.g. ``"beam.thickness"``.
    value : object
        The value that was given.
    reason : str
        What is wrong with it, e.g. ``"must be > 0 (metres)"``.

    Examples
    --------
    >>> str(ConfigError("beam.thickness", -0.001, "must be > 0 (metres)"))
    'beam.thickness = -0.001: must be > 0 (metres)'
    >>> str(ConfigError("patches[9].d31", NO_VALUE, "the beam has 4 patches"))
    'patches[9].d31: the beam has 4 patches'
    """

    _field_names = ("field", "value", "reason")

    def __init__(self, field: str, value: object, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}: {reason}" if value is NO_VALUE
                         else f"{field} = {value!r}: {reason}")


class AssumptionError(SmartBeamError, ValueError):
    """A problem violates an assumption a method needs (stated in physical terms)."""


class InfeasibleError(SmartBeamError):
    """The requested performance level (e.g. an H-infinity gamma) is not achievable.

    Attributes
    ----------
    gamma : float or None
        The level found not achievable (or near which the design failed).
    lower_bound : float or None
        A known lower bound on the achievable level (e.g. the D11 Parrott bound).
    stage : str or None
        Where the check failed (e.g. ``"X"``, ``"Y"``, ``"coupling"``).
    """

    _field_names = ("gamma", "lower_bound", "stage")

    def __init__(self, message: str, *, gamma: float | None = None,
                 lower_bound: float | None = None, stage: str | None = None):
        super().__init__(message)
        self.gamma = gamma
        self.lower_bound = lower_bound
        self.stage = stage


class ConvergenceError(SmartBeamError, RuntimeError):
    """An iteration hit its bound on iteration count or wall time (or could not certify).

    Attributes
    ----------
    iterations : int or None
        Iterations (evaluations, samples, frequencies) done when it stopped.
    elapsed : float or None
        Wall time spent (s), where measured.
    last : object or None
        The last iterate or bracket reached (e.g. the gamma near which a certificate
        failed, or ``(lo, hi)`` of a gamma bracket).
    """

    _field_names = ("iterations", "elapsed", "last")

    def __init__(self, message: str, *, iterations: int | None = None,
                 elapsed: float | None = None, last: Any = None):
        super().__init__(message)
        self.iterations = iterations
        self.elapsed = elapsed
        self.last = last


@dataclass(frozen=True, eq=False)
class Failure:
    """A failed computation stored as a value (in place of its result).

    ``kind`` is the exception's type name, ``message`` its text and ``fields`` its
    structured values (read-only mapping; see :attr:`SmartBeamError.fields`).
    ``str(failure)`` is ``"kind: message"``.

    Examples
    --------
    >>> f = Failure.from_exception(InfeasibleError("gamma = 0.5 is not achievable", gamma=0.5))
    >>> str(f), f.fields["gamma"]
    ('InfeasibleError: gamma = 0.5 is not achievable', 0.5)
    """

    kind: str
    message: str
    fields: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self):
        object.__setattr__(self, "fields", MappingProxyType(dict(self.fields)))

    @classmethod
    def from_exception(cls, e: BaseException) -> Failure:
        """The failure ``e`` reports (its fields from :attr:`SmartBeamError.fields`)."""
        return cls(type(e).__name__, str(e), dict(getattr(e, "fields", None) or {}))

    def __str__(self) -> str:
        return f"{self.kind}: {self.message}"

    def __reduce__(self):
        return (type(self), (self.kind, self.message, dict(self.fields)))
