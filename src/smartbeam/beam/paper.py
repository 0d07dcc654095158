"""The paper's example beam (Table 1): aluminium cantilever, four collocated patch pairs."""

from __future__ import annotations

from dataclasses import replace

from .spec import Material, PiezoMaterial, PiezoPatch, SmartBeam

__all__ = ["paper_beam", "paper_weight", "PAPER_TABLE_1"]

#: Table 1 of the paper, SI units (density read as kg/m^3: errata in docs/paper-reproduction.md).
PAPER_TABLE_1 = {
    "length": 1.023,
    "width": 0.04995,
    "thickness": 0.00285,
    "density": 2712.6,
    "youngs_modulus": 6.94e10,
    "d31": -210e-12,
    "g31": -11.5e-3,
    "k31": -0.34,
    "piezo_youngs_modulus": 6.9e10,
    "piezo_width": 0.0258,
    "piezo_thickness": 0.001,
}


def paper_beam(n_elements: int = 4, theory: str = "euler-bernoulli", **overrides) -> SmartBeam:
    """The Table 1 smart beam: four patch pairs, one per quarter of the length.

    Any :class:`~smartbeam.SmartBeam` field can be overridden; an overridden ``length`` keeps
    the patches at the quarters. The piezo layers have the host's density, as the paper
    assumes (Eq. 2.10).

    Examples
    --------
    >>> import smartbeam as sb
    >>> spec = sb.paper_beam(length=2.0)
    >>> [(p.start, p.end) for p in spec.patches][-1]
    (1.5, 2.0)
    """
    t = PAPER_TABLE_1
    length = overrides.pop("length", t["length"])
    host = Material(youngs_modulus=t["youngs_modulus"], density=t["density"])
    piezo = PiezoMaterial(youngs_modulus=t["piezo_youngs_modulus"], d31=t["d31"],
                          density=t["density"], g31=t["g31"], k31=t["k31"])
    patches = tuple(
        PiezoPatch(start=length * i / 4, end=length * (i + 1) / 4, width=t["piezo_width"],
                   thickness=t["piezo_thickness"])
        for i in range(4)
    )
    spec = SmartBeam(length=length, width=t["width"], thickness=t["thickness"], material=host,
                     piezo=piezo, patches=patches, n_elements=n_elements, theory=theory)
    return replace(spec, **overrides) if overrides else spec


def paper_weight():
    """The paper's performance weight (Eq. 3.26), (s^2 + 2 s + 10) / (s^2 + 70 s + 0.01).

    Examples
    --------
    >>> import numpy as np
    >>> from smartbeam.systems.freqresp import freqresp
    >>> g = freqresp(paper_weight(), [0.0, 10.0])[0, 0]
    >>> np.round(np.abs(g), 3).tolist()
    [1000.0, 0.13]
    """
    import control

    return control.ss(control.tf([1.0, 2.0, 10.0], [1.0, 70.0, 0.01]))
