"""Deprecated: the uncertainty blocks moved to :mod:`smartbeam.systems.blocks`."""

from .._moved import moved

__getattr__ = moved(__name__, dict.fromkeys(
    ["RealRepeated", "ComplexRepeated", "ComplexFull", "Structure", "as_structure"],
    "smartbeam.systems.blocks"))
