"""Impedance algebra of the radial bus tree in O(M + N), without the N x N impedance matrix.

With converter currents x_k (common grid frame, generator convention: out of the converter),
every branch carries the sum of the currents of the converters in the subtree below it, so

    S[m]  = sum of x_k over the converters in bus m's subtree          (one pass, leaves first)
    V[m]  = V[parent(m)] + zb[m] S[m],  V[GCP] = 0                     (one pass, root first)
    (Z x)_k = zg * sum(x) + V[bus(k)] + zt[k] x_k

which is `Z @ x` of paper eq. 6 (`U = E + Z I`) with Z[k][j] = Zg + (branches shared by the
paths of k and j) + Zt[k] on the diagonal. Both passes run level by level of the tree with
numpy, so x may carry extra trailing dimensions (several current vectors at once).
"""
from __future__ import annotations

import numpy as np

from harness.powersystem.model import PowerSystem


class Tree:
    """The bus tree of a `PowerSystem`, arranged for the two passes."""

    def __init__(self, bus_parent, conv_bus):
        self.parent = np.asarray(bus_parent, dtype=np.intp) - 1      # 0-based, -1 = GCP
        self.conv = np.asarray(conv_bus, dtype=np.intp) - 1
        m = len(self.parent)
        depth = np.zeros(m, dtype=np.intp)
        for b in range(m):                                           # parents come first
            p = self.parent[b]
            depth[b] = 0 if p < 0 else depth[p] + 1
        order = np.argsort(depth, kind="stable")
        bounds = np.searchsorted(depth[order], np.arange(depth.max(initial=-1) + 2))
        #: bus indices per depth, root level first
        self.levels = [order[bounds[d]:bounds[d + 1]] for d in range(len(bounds) - 1)]
        self.m, self.n = m, len(self.conv)

    @classmethod
    def of(cls, system: PowerSystem) -> "Tree":
        return cls(system.bus_parent, system.conv_bus)

    def subtree_currents(self, x: np.ndarray) -> np.ndarray:
        """S[m]: the current through the branch into bus m (sum over its subtree)."""
        x = np.asarray(x, dtype=complex)
        s = np.zeros((self.m,) + x.shape[1:], dtype=complex)
        np.add.at(s, self.conv, x)
        for level in reversed(self.levels[1:]):                      # depth >= 1 has a bus parent
            np.add.at(s, self.parent[level], s[level])
        return s

    def rises(self, zb: np.ndarray, x: np.ndarray) -> np.ndarray:
        """V[m]: voltage of bus m minus the GCP voltage."""
        zb = np.asarray(zb, dtype=complex).reshape((self.m,) + (1,) * (np.ndim(x) - 1))
        drop = zb * self.subtree_currents(x)
        v = np.zeros_like(drop)
        for d, level in enumerate(self.levels):
            v[level] = drop[level] if d == 0 else v[self.parent[level]] + drop[level]
        return v


def apply_z(system: PowerSystem, x, zg: complex | None = None, tree: Tree | None = None) -> np.ndarray:
    """`Z @ x` in O(M + N); `zg` overrides the grid impedance."""
    tree = tree or Tree.of(system)
    zg = system.grid.zg if zg is None else zg
    x = np.asarray(x, dtype=complex)
    zt = np.asarray(system.zt, dtype=complex).reshape((tree.n,) + (1,) * (x.ndim - 1))
    return zg * x.sum(axis=0) + tree.rises(system.zb, x)[tree.conv] + zt * x


def bus_voltages(system: PowerSystem, u0: complex, x, tree: Tree | None = None) -> np.ndarray:
    """Bus voltages for the GCP voltage `u0` and converter currents x (the network FMU's
    `ub` monitors)."""
    tree = tree or Tree.of(system)
    return u0 + tree.rises(system.zb, x)


def converter_terminals(system: PowerSystem, u0: complex, x, tree: Tree | None = None) -> np.ndarray:
    """Converter terminal voltages for the GCP voltage `u0` and currents x (the network FMU's
    `u` outputs: bus voltage + zt[k] x_k)."""
    tree = tree or Tree.of(system)
    x = np.asarray(x, dtype=complex)
    return u0 + tree.rises(system.zb, x)[tree.conv] + np.asarray(system.zt, dtype=complex) * x


def z_matrix(system: PowerSystem, zg: complex | None = None) -> np.ndarray:
    """The dense Z (N x N, complex p.u.) with U = E + Z I. O(N^2) memory: for the monolithic
    reference and small systems; everything O(N) goes through `apply_z`."""
    return apply_z(system, np.eye(system.n, dtype=complex), zg)
