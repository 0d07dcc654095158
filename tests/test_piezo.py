"""Piezoelectric actuation and sensing: bimorph closed form, reciprocity, signs."""

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

import smartbeam as sb


def test_actuator_moment_per_volt_of_a_table_1_patch():
    # |M_A / V| = E_A |d31| b_A (h + h_A)/2 = 7.1965e-4 N m / V
    model = sb.assemble(sb.paper_beam())
    B = model.actuator_matrix
    assert_allclose(np.abs(B[:, 1]).max(), 6.9e10 * 210e-12 * 0.0258 * (0.00285 + 0.001) / 2,
                    rtol=1e-12)
    # equal and opposite moments at the patch ends: a patch does no net work on a rotation
    assert_allclose(B[model.dof_index(1, "theta"), 1], -B[model.dof_index(2, "theta"), 1])


def test_bimorph_cantilever_matches_closed_form():
    """Two layers, opposite poling, V across the total thickness t = 2 h_p, no host.

    The package models the bottom layer as the actuator; the top layer of a bimorph with
    opposite poling is its mirror image (z -> -z with the field reversed), so it applies the
    same moment. Each layer sees V/2, hence w = 2 * w_bottom(V/2). The host is made
    vanishingly thin and soft, so only the element and assembly code are tested here.
    """
    hp, L, V = 0.5e-3, 0.1, 100.0
    host = sb.Material(youngs_modulus=1.0, density=1.0)
    piezo = sb.PiezoMaterial(youngs_modulus=6.9e10, d31=-210e-12, density=7600.0)
    spec = sb.SmartBeam(length=L, width=0.01, thickness=1e-12, material=host, piezo=piezo,
                        patches=(sb.PiezoPatch(0.0, L, 0.01, hp),), n_elements=8)
    model = sb.assemble(spec)
    u = 2 * model.static_displacement(voltage=[V / 2])
    x = model.nodes[1:]
    w = u[[model.dof_index(i, "w") for i in range(1, model.n_nodes)]]
    t = 2 * hp
    assert_allclose(w, 3 * piezo.d31 * V * x**2 / (2 * t**2), rtol=1e-8)


def test_sign_convention_tip_force_up_and_positive_voltage_down():
    # docs/model.md: +w is up; a positive tip force lifts the tip; with d31 < 0 a positive
    # voltage on the bottom actuators shortens the bottom fibres and bends the tip down.
    model = sb.assemble(sb.paper_beam(n_elements=8))
    tip = model.dof_index(-1, "w")
    assert model.static_displacement(force={-1: 1.0})[tip] > 0
    assert model.static_displacement(voltage=[1.0] * 4)[tip] < 0


@pytest.mark.parametrize("patch", range(4))
def test_reciprocity_charge_per_newton_equals_minus_deflection_per_volt(patch):
    """Maxwell-Betti: the sensor charge map is -1 times the actuator map for collocated
    identical layers (top electrode charge, bottom actuator), so
    q_patch / F_tip = -(w_tip / V_patch)."""
    model = sb.assemble(sb.paper_beam(n_elements=32))
    tip = model.dof_index(-1, "w")
    u_force = model.static_displacement(force={-1: 1.0})
    q_per_newton = (model.sensor_charge_matrix @ u_force)[patch]
    v = np.zeros(4)
    v[patch] = 1.0
    w_per_volt = model.static_displacement(voltage=v)[tip]
    assert_allclose(q_per_newton, -w_per_volt, rtol=1e-10)
    assert abs(w_per_volt) > 0


def test_patches_are_meshed_at_their_ends():
    spec = replace(sb.paper_beam(n_elements=3),
                   patches=(sb.PiezoPatch(0.1, 0.3, 0.0258, 0.001),))
    model = sb.assemble(spec)
    assert np.any(np.isclose(model.nodes, 0.1)) and np.any(np.isclose(model.nodes, 0.3))
    assert model.n_nodes == 6
