"""The O(M + N) tree algebra (`harness.powersystem.tree`, `operating.offset_terms`) against an
independent nodal solve: the admittance matrix of the whole circuit (Thevenin source as its
Norton equivalent, every branch and converter impedance as an admittance), solved by numpy.

Tolerance 1e-10 p.u.: the Y-bus entries are 1/z with |z| down to 1e-4 p.u., so the nodal
solution carries a relative round-off of about cond(Y) * 1e-16 <= 1e-12 at these sizes; the
tree passes are sums of at most M terms of order 1. Both sit far below 1e-10.
"""
from __future__ import annotations

import numpy as np
import pytest

from harness.powersystem import ConverterData, GridData, PowerSystem
from harness.powersystem.operating import offset_terms, terminal_voltages
from harness.powersystem.tree import apply_z, bus_voltages, converter_terminals, z_matrix

TOL = 1e-10


def random_plant(rng: np.random.Generator, m: int, zero_branches: bool = False) -> PowerSystem:
    """A random radial tree of m buses: random parents (parents first), some buses without
    converters (junctions), some with several; 'transformer' branches of high X/R and 'lines'
    of low X/R mixed."""
    parent = tuple(int(rng.integers(0, b)) for b in range(1, m + 1))
    zb = []
    for _ in range(m):
        if rng.random() < 0.2:            # a transformer: x/r ~ 20-40
            x = rng.uniform(0.02, 0.15)
            zb.append(complex(x / rng.uniform(20, 40), x))
        else:                             # a cable section
            zb.append(complex(*rng.uniform(1e-4, 0.02, 2)))
    if zero_branches:
        zb = [0j if rng.random() < 0.15 else z for z in zb]
    conv_bus = []
    for b in range(1, m + 1):
        conv_bus += [b] * int(rng.choice([0, 1, 1, 2, 3]))   # 0: a junction bus
    if not conv_bus:
        conv_bus = [m]
    rng.shuffle(conv_bus)
    n = len(conv_bus)
    zt = tuple(complex(*rng.uniform(1e-3, 0.1, 2)) for _ in range(n))
    convs = tuple(ConverterData(f"c{k}", complex(*rng.normal(size=2)), complex(*rng.normal(size=2)))
                  for k in range(n))
    return PowerSystem(2.0, 50.0, GridData(1.0, complex(*rng.uniform(0.01, 0.3, 2)), None),
                       parent, tuple(zb), tuple(conv_bus), zt, convs)


def nodal_solve(system: PowerSystem, e: complex, x: np.ndarray, zg: complex | None = None):
    """Node voltages [GCP, buses 1..M, terminals 1..N] of the circuit from its Y-bus.
    Converter k injects x_k at its terminal (generator convention). A zero branch makes its
    bus the same node as its parent."""
    m, n = system.m, system.n
    zg = system.grid.zg if zg is None else zg
    size = 1 + m + n
    y = np.zeros((size, size), dtype=complex)
    inj = np.zeros(size, dtype=complex)

    def admittance(a: int, b: int, z: complex) -> None:
        g = 1 / z
        y[a, a] += g
        y[b, b] += g
        y[a, b] -= g
        y[b, a] -= g

    node = list(range(size))
    y[0, 0] += 1 / zg                    # Norton equivalent of E behind Zg
    inj[0] += e / zg
    for b, (p, z) in enumerate(zip(system.bus_parent, system.zb), start=1):
        if z == 0:
            node[b] = node[p]
        else:
            admittance(node[p], b, z)
    for k, (b, z) in enumerate(zip(system.conv_bus, system.zt)):
        admittance(node[b], 1 + m + k, z)
        inj[1 + m + k] += x[k]
    used = sorted(set(node))
    keep = np.array(used)
    v = np.zeros(size, dtype=complex)
    v[keep] = np.linalg.solve(y[np.ix_(keep, keep)], inj[keep])
    v = v[node]
    return v[0], v[1:1 + m], v[1 + m:]


@pytest.mark.parametrize("seed, m", [(1, 1), (2, 5), (3, 30), (4, 120), (5, 300)])
def test_tree_against_the_nodal_solve(seed, m):
    rng = np.random.default_rng(seed)
    system = random_plant(rng, m)
    x = rng.normal(size=system.n) + 1j * rng.normal(size=system.n)
    e = complex(*rng.normal(size=2))
    v_gcp, v_bus, v_term = nodal_solve(system, e, x)
    assert abs(v_gcp - (e + system.grid.zg * x.sum())) < TOL
    np.testing.assert_allclose(bus_voltages(system, v_gcp, x), v_bus, rtol=0, atol=TOL)
    np.testing.assert_allclose(converter_terminals(system, v_gcp, x), v_term, rtol=0, atol=TOL)
    np.testing.assert_allclose(e + apply_z(system, x), v_term, rtol=0, atol=TOL)


@pytest.mark.parametrize("seed, m", [(11, 8), (12, 80), (13, 300)])
def test_offsets_and_terminal_voltages_against_the_nodal_solve(seed, m):
    # eq. 12 with random PLL angles: a_k = Im((U_k - E) e^{-j delta_k}), U from the Y-bus
    rng = np.random.default_rng(seed)
    system = random_plant(rng, m)
    delta = rng.uniform(-np.pi, np.pi, system.n)
    i_dq = np.array([c.i_fault for c in system.converters])
    x = i_dq * np.exp(1j * delta)
    zg = 0.02 + 0.4j
    e = 0.3 * np.exp(0.4j)
    _, _, u = nodal_solve(system, e, x, zg)
    a_nodal = np.imag((u - e) * np.exp(-1j * delta))
    np.testing.assert_allclose(offset_terms(system, list(i_dq), delta, zg=zg), a_nodal,
                               rtol=0, atol=TOL)
    np.testing.assert_allclose(terminal_voltages(system, delta, list(i_dq), e=e, zg=zg), u,
                               rtol=0, atol=TOL)


@pytest.mark.parametrize("seed", [21, 22])
def test_zero_branches_put_buses_together(seed):
    # a zero branch makes a bus one node with its parent (several converters on one bus)
    rng = np.random.default_rng(seed)
    system = random_plant(rng, 60, zero_branches=True)
    assert 0j in system.zb
    x = rng.normal(size=system.n) + 1j * rng.normal(size=system.n)
    v_gcp, v_bus, v_term = nodal_solve(system, 1.0, x)
    np.testing.assert_allclose(bus_voltages(system, v_gcp, x), v_bus, rtol=0, atol=TOL)
    np.testing.assert_allclose(converter_terminals(system, v_gcp, x), v_term, rtol=0, atol=TOL)


def test_dense_z_matrix_is_the_tree_operator():
    rng = np.random.default_rng(31)
    system = random_plant(rng, 25)
    x = rng.normal(size=(system.n, 3)) + 1j * rng.normal(size=(system.n, 3))
    np.testing.assert_allclose(z_matrix(system) @ x, apply_z(system, x), rtol=0, atol=1e-12)
    # and it is symmetric (a passive reciprocal network)
    z = z_matrix(system)
    np.testing.assert_allclose(z, z.T, rtol=0, atol=1e-15)
