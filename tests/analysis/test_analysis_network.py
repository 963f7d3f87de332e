"""Operating-point algebra (offset terms, equilibria, steady-state angles) against hand
derivations and the paper's Table II; the tree algebra itself: tests/analysis/test_powersystem_tree.py."""
from __future__ import annotations

import cmath
import dataclasses
import math

import numpy as np
import pytest

from harness.powersystem import operating as network
from harness.powersystem.model import NetworkError
from harness.powersystem.tree import z_matrix
from harness.powersystem import ConverterData, Fault, GridData, PowerSystem
from paper_systems import case_a, case_b

# Table II true values are printed with 4 decimals: +-0.0005 is half a unit of the last digit
# plus the paper's own rounding of the line data
TABLE_TOL = 5e-4


def test_case_a_offset_matches_table_ii():
    a = network.offset_terms(case_a(), "fault")
    assert abs(a[0]) == pytest.approx(0.1029, abs=TABLE_TOL)
    # hand derivation: I = -j1 makes Im(Z I) = -Re(Z_sum)
    z_line = 5 * (0.1153 + 0.3299j) / (35**2 / 2)
    assert a[0] == pytest.approx(-(0.1 + 0.002 + z_line.real), rel=1e-12)


def test_case_b_offsets_match_table_ii():
    a = network.offset_terms(case_b(), "fault")
    assert abs(a[0]) == pytest.approx(0.1039, abs=TABLE_TOL)
    assert abs(a[1]) == pytest.approx(0.1133, abs=TABLE_TOL)


def test_no_equilibrium_in_the_paper_faults_but_before_them():
    for system in (case_a(), case_b()):
        assert network.equilibrium_exists(system, "fault") == [False] * len(system.converters)
        assert network.equilibrium_exists(system, "normal") == [True] * len(system.converters)
    # a deeper residual voltage than |a| restores the equilibrium (eq. 11)
    assert network.equilibrium_exists(case_a(), "fault", u_g=0.2) == [True]


def _two_node(parent2: int) -> PowerSystem:
    return PowerSystem(
        s_base_mva=1.0, f_nom=50.0, grid=GridData(1.0, 0.01 + 0.1j, None),
        bus_parent=(0, parent2), zb=(0.02 + 0.2j, 0.03 + 0.4j), conv_bus=(1, 2),
        zt=(0.001 + 0.05j, 0.002 + 0.07j),
        converters=(ConverterData("a", 1.0, -1j), ConverterData("b", 0.5, -0.5j)))


def test_z_matrix_chain_by_hand():
    # GCP -Zb1- node1 -Zb2- node2: the paths share Zb1 only
    zg, zb1, zb2, zt1, zt2 = 0.01 + 0.1j, 0.02 + 0.2j, 0.03 + 0.4j, 0.001 + 0.05j, 0.002 + 0.07j
    expected = np.array([[zg + zb1 + zt1, zg + zb1],
                         [zg + zb1, zg + zb1 + zb2 + zt2]])
    np.testing.assert_allclose(z_matrix(_two_node(1)), expected, rtol=0, atol=1e-15)


def test_z_matrix_star_by_hand():
    # both nodes hang from the GCP: only Zg is common
    zg, zb1, zb2, zt1, zt2 = 0.01 + 0.1j, 0.02 + 0.2j, 0.03 + 0.4j, 0.001 + 0.05j, 0.002 + 0.07j
    expected = np.array([[zg + zb1 + zt1, zg], [zg, zg + zb2 + zt2]])
    np.testing.assert_allclose(z_matrix(_two_node(0)), expected, rtol=0, atol=1e-15)


def test_z_matrix_is_the_solution_of_the_circuit():
    # independent check: node voltages by walking the tree with subtree currents (KCL), for a
    # random 6-node tree and random currents
    rng = np.random.default_rng(7)
    n = 6
    parent = tuple(int(rng.integers(0, k)) for k in range(1, n + 1))
    zb = tuple(complex(*rng.uniform(0.001, 0.1, 2)) for _ in range(n))
    zt = tuple(complex(*rng.uniform(0.001, 0.1, 2)) for _ in range(n))
    convs = tuple(ConverterData(f"c{k}", 1.0, 0.0) for k in range(1, n + 1))
    system = PowerSystem(1.0, 50.0, GridData(1.0, 0.05 + 0.2j, None), parent, zb,
                         tuple(range(1, n + 1)), zt, convs)
    i = rng.normal(size=n) + 1j * rng.normal(size=n)
    sub = i.copy()
    for k in range(n, 0, -1):
        if parent[k - 1]:
            sub[parent[k - 1] - 1] += sub[k - 1]
    e = 1.0
    v0 = e + (0.05 + 0.2j) * i.sum()
    v = np.zeros(n, dtype=complex)
    for k in range(1, n + 1):
        up = v0 if parent[k - 1] == 0 else v[parent[k - 1] - 1]
        v[k - 1] = up + zb[k - 1] * sub[k - 1]
    u = v + np.array(zt) * i
    np.testing.assert_allclose(e + z_matrix(system) @ i, u, rtol=1e-13)


def test_bad_trees_are_rejected_with_the_bus():
    two = (ConverterData("a", 1.0, 0), ConverterData("b", 1.0, 0))
    with pytest.raises(NetworkError, match="bus 2 has parent 2"):
        PowerSystem(1.0, 50.0, GridData(1.0, 0.1j, None), (0, 2), (0.1j, 0.1j), (1, 2),
                    (0.1j, 0.1j), two)
    with pytest.raises(NetworkError, match="zt 1 entries"):
        PowerSystem(1.0, 50.0, GridData(1.0, 0.1j, None), (0,), (0.1j,), (1, 1), (0.1j,), two)
    with pytest.raises(NetworkError, match="converter 'b': bus 3 is not a bus"):
        PowerSystem(1.0, 50.0, GridData(1.0, 0.1j, None), (0, 1), (0.1j, 0.1j), (1, 3),
                    (0.1j, 0.1j), two)


def test_offsets_with_angles_follow_eq_5():
    # eq. 5: I_j seen from k is rotated by delta_j - delta_k
    system = case_b()
    d = [0.3, -0.4]
    z = z_matrix(system)
    i = np.array([0.5, 0.5 + 0.1j])
    a1 = (z[0, 0] * i[0] + z[0, 1] * i[1] * cmath.exp(1j * (d[1] - d[0]))).imag
    a2 = (z[1, 0] * i[0] * cmath.exp(1j * (d[0] - d[1])) + z[1, 1] * i[1]).imag
    np.testing.assert_allclose(network.offset_terms(system, list(i), d), [a1, a2], rtol=1e-13)


@pytest.mark.parametrize("make", [case_a, case_b])
def test_steady_state_angles_give_zero_u_q(make):
    system = make()
    d = np.array(network.steady_state_angles(system, "normal"))
    u = network.terminal_voltages(system, d, "normal")
    u_dq = u * np.exp(-1j * d)
    # the root tolerance is 1e-9 rad; |u| ~ 1 p.u. so u_q below 1e-9 p.u.
    np.testing.assert_allclose(u_dq.imag, 0.0, atol=1e-9)
    assert np.all(u_dq.real > 0)
    # and the same through eq. 7: u_q = -U_g sin(delta) + a(delta)
    a = network.offset_terms(system, "normal", d)
    np.testing.assert_allclose(-np.sin(d) + a, 0.0, atol=1e-9)


def test_steady_state_single_converter_closed_form():
    # one converter, E = 1: U = 1 + Z i e^{j d} with d = arg U  <=>  sin(d) = Im(Z i) = a
    # (eq. 11), on the right zero crossing
    system = case_a()
    a = network.offset_terms(system, "normal")[0]
    assert network.steady_state_angles(system)[0] == pytest.approx(math.asin(a), abs=1e-10)


def test_fault_steady_state_when_it_exists():
    # Case A with a 0.5 p.u. residual: |a| = 0.103 < 0.5, so delta = jump + asin(a / U_g)
    f = Fault(0.2, 0.7, residual=0.5, phase_jump=-0.3)
    a_sys = case_a()
    system = dataclasses.replace(a_sys, grid=GridData(1.0, a_sys.grid.zg, f))
    d = network.steady_state_angles(system, "fault")[0]
    a = network.offset_terms(system, "fault")[0]
    assert d == pytest.approx(-0.3 + math.asin(a / 0.5), abs=1e-10)


@pytest.mark.parametrize("make", [case_a, case_b])
def test_no_fault_equilibrium_is_reported(make):
    with pytest.raises(network.NoEquilibrium, match="smallest margin"):
        network.steady_state_angles(make(), "fault")
