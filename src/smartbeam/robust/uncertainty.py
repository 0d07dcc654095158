"""Deprecated: the uncertain plant moved to :mod:`smartbeam.systems.uncertain`."""

from .._moved import moved

__getattr__ = moved(__name__, dict.fromkeys(
    ["ParametricUncertainty", "UncertainPlant", "uncertain_plant", "CHANNELS",
     "balanced_factors"], "smartbeam.systems.uncertain"))
