"""Deprecated: the output folder of ``smartbeam run`` moved to :mod:`smartbeam._outdir`."""

from .._moved import moved

__getattr__ = moved(__name__, dict.fromkeys(
    ["atomic_outdir", "default_outdir", "check_outdir", "MAX_SUFFIX"], "smartbeam._outdir"))
