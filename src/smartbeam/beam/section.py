"""Cross-section properties of the host beam, with or without a bonded patch pair.

Over a patch the section is a symmetric laminate: the host (b, h) plus a sensor layer on top
and an actuator layer at the bottom, each (b_p, h_p) at lever arm z_p = (h + h_p) / 2:

    EI  = E b h^3/12 + 2 E_p b_p (h_p^3/12 + h_p z_p^2)
    rhoA = rho b h + 2 rho_p b_p h_p
    rhoI = rho b h^3/12 + 2 rho_p b_p (h_p^3/12 + h_p z_p^2)
    kGA = kappa (G b h + 2 G_p b_p h_p)

(the layers are symmetric, so the neutral axis stays at the host mid-plane).
"""

from __future__ import annotations

from dataclasses import dataclass

from .spec import PiezoPatch, SmartBeam

__all__ = ["Section", "section"]


@dataclass(frozen=True)
class Section:
    """Resultant properties of a cross-section (SI units)."""

    EI: float      # bending stiffness, N m^2
    kGA: float     # shear stiffness, N
    rhoA: float    # mass per length, kg/m
    rhoI: float    # rotary inertia per length, kg m
    # piezo coupling: moment per volt of the actuator layer and charge per unit curvature
    # (slope difference) of the sensor layer; 0 where there is no patch
    actuator_moment_per_volt: float = 0.0   # N m / V
    sensor_charge_per_rad: float = 0.0      # C / rad


def section(spec: SmartBeam, patch: PiezoPatch | None = None) -> Section:
    """Section properties of the host alone (``patch=None``) or of the laminate over ``patch``.

    Examples
    --------
    >>> import smartbeam as sb
    >>> spec = sb.paper_beam()
    >>> s = section(spec, spec.patches[0])
    >>> round(s.EI, 3), round(s.actuator_moment_per_volt, 10)
    (20.177, -0.0007196459)
    """
    m, b, h = spec.material, spec.width, spec.thickness
    EI = m.youngs_modulus * b * h**3 / 12.0
    rhoA = m.density * b * h
    rhoI = m.density * b * h**3 / 12.0
    GA = m.shear_modulus * b * h
    kappa = m.shear_coefficient
    if patch is None:
        return Section(EI=EI, kGA=kappa * GA, rhoA=rhoA, rhoI=rhoI)
    p = spec.piezo
    bp, hp = patch.width, patch.thickness
    zp = 0.5 * (h + hp)
    second = hp**3 / 12.0 + hp * zp**2          # per unit width, one layer
    EI += 2.0 * p.youngs_modulus * bp * second
    rhoA += 2.0 * p.density * bp * hp
    rhoI += 2.0 * p.density * bp * second
    GA += 2.0 * p.shear_modulus * bp * hp
    # Eq. (2.13): actuator at the bottom, z in [-h/2 - hp, -h/2], field E3 = V / hp along the
    # poling (+z).  Virtual work of the induced stress -Q11 d31 E3 on the strain -z dtheta/dx
    # gives a moment m_A = Q11 d31 b_p (h + h_p)/2 per volt, applied +m_A at the patch's end
    # node and -m_A at its start node (theta DOFs).  With d31 < 0, m_A < 0.
    # A patch's own d31 (PiezoPatch.d31) overrides the material's for both of its layers.
    d31 = p.d31 if patch.d31 is None else patch.d31
    m_a = p.youngs_modulus * d31 * bp * zp
    # Eq. (2.6): sensor at the top, charge on its electrode q = int D3 dS with
    # D3 = Q11 d31 eps_x and eps_x = -z_s dtheta/dx, z_s = (h + h_p)/2:
    # q = -Q11 d31 b_p z_s (theta_end - theta_start).
    c_s = -p.youngs_modulus * d31 * bp * zp
    return Section(EI=EI, kGA=kappa * GA, rhoA=rhoA, rhoI=rhoI,
                   actuator_moment_per_volt=m_a, sensor_charge_per_rad=c_s)
