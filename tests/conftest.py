"""Shared test helpers: analytic references that do not use the package's FE code."""

from __future__ import annotations

import numpy as np
from hypothesis import settings

# one deterministic profile for everyone (a newcomer's run is the one CI checks): the same
# examples every run, no example database carried between runs
settings.register_profile("smartbeam", deadline=None, max_examples=25, derandomize=True,
                          database=None)
settings.load_profile("smartbeam")

# roots of cos(x) cosh(x) = -1 (cantilever) and = +1 (clamped-clamped), textbooks
CANTILEVER_BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382, 10.9955407349,
                              14.1371683910, 17.2787595320])
CLAMPED_BETA_L = np.array([4.7300407449, 7.8532046241, 10.9956078380, 14.1371654913])


def laminate_properties(spec):
    """EI and rho*A of host + two full-length layers (the laminate of docs/model.md)."""
    E, b, h, rho = spec.material.youngs_modulus, spec.width, spec.thickness, spec.material.density
    EI = E * b * h**3 / 12
    rhoA = rho * b * h
    if spec.patches:
        p, bp, hp = spec.piezo, spec.patches[0].width, spec.patches[0].thickness
        EI += 2 * p.youngs_modulus * bp * (hp**3 / 12 + hp * (h / 2 + hp / 2) ** 2)
        rhoA += 2 * p.density * bp * hp
    return EI, rhoA


def euler_bernoulli_frequencies(spec, beta_l):
    EI, rhoA = laminate_properties(spec)
    L = spec.length
    return np.asarray(beta_l) ** 2 / (2 * np.pi * L**2) * np.sqrt(EI / rhoA)
