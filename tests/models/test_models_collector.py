"""GridSync.CollectorNetwork against an independent numpy nodal (Y-bus) solve of the same tree.

The model sweeps the tree (currents up, voltages down); the reference never walks it: it builds
the nodal admittance matrix of every bus and converter terminal, with the grid-connection point
as the slack (voltage u0), and solves Y_ff V_f = I_f - Y_fs u0 for the injected converter currents.

Tolerance: the dense solve's error grows with cond(Y_ff) (about 1e4-1e5 for these trees, so
up to some 1e-12 p.u.); one step of iterative refinement corrects it, and the size of that
correction, asserted below TOL/10, bounds the reference's own error. The FMU adds O(depth)
roundings of order 1e-16. Hence 1e-10 p.u.
"""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description

from harness.scenario.network_fmu import overrides, topology
from models_fmu import FMUS, MODELICA, Sim

TOL = 1e-10


def nodal_solve(bus_parent, conv_bus, zb, zt, u0, i):
    """(u terminals, ub buses, i0) from the nodal equations. Nodes: 0 = GCP (slack), 1..M buses,
    M+1..M+N converter terminals; branch m joins bus_parent[m] and bus m, converter k joins
    conv_bus[k] and its terminal M+k. Converter currents are injected at their terminals."""
    m, n = len(bus_parent), len(conv_bus)
    y = np.zeros((1 + m + n, 1 + m + n), dtype=complex)

    def branch(a, b, z):
        y[a, a] += 1 / z
        y[b, b] += 1 / z
        y[a, b] -= 1 / z
        y[b, a] -= 1 / z

    for bus, (p, z) in enumerate(zip(bus_parent, zb), start=1):
        branch(p, bus, z)
    for k, (b, z) in enumerate(zip(conv_bus, zt), start=1):
        branch(b, m + k, z)
    injected = np.concatenate([np.zeros(m, dtype=complex), i])
    yff, yfs = y[1:, 1:], y[1:, 0]
    rhs = injected - yfs * u0
    v = np.linalg.solve(yff, rhs)
    correction = np.linalg.solve(yff, rhs - yff @ v)   # one step of iterative refinement
    v += correction
    # relative to the solution's size (1 for voltages; about 100 for their derivatives)
    assert np.abs(correction).max() < TOL / 10 * max(1.0, np.abs(v).max() / 10), \
        "the reference itself is not good to the test's tolerance"
    # the slack's nodal current is what node 0 injects into the network: i0 flows the other way
    i0 = -(y[0, 0] * u0 + y[0, 1:] @ v)
    return v[m:], v[:m], i0


def random_plant(rng, m, n, chain=0):
    """A radial tree of m buses (a chain of `chain` buses first, then random parents, some
    buses without converters) and n converters on random buses (several per bus)."""
    parent = [0]
    for bus in range(2, m + 1):
        parent.append(bus - 1 if bus <= chain else int(rng.integers(0, bus)))
    hosts = rng.choice(np.arange(1, m + 1), size=max(1, (2 * m) // 3), replace=False)
    conv = [int(rng.choice(hosts)) for _ in range(n)]
    # impedances of lines and transformers on a plant's base; no near-zero one, which would
    # make Y ill-conditioned (a zero branch is tested on its own)
    zb = rng.uniform(5e-3, 0.05, m) + 1j * rng.uniform(0.02, 0.15, m)
    zt = rng.uniform(5e-3, 0.05, n) + 1j * rng.uniform(0.05, 0.2, n)
    return parent, conv, zb, zt


def parameters(zb, zt):
    params = {}
    for k, z in enumerate(zb, start=1):
        params.update({f"Rb[{k}]": z.real, f"Xb[{k}]": z.imag})
    for k, z in enumerate(zt, start=1):
        params.update({f"Rt[{k}]": z.real, f"Xt[{k}]": z.imag})
    return params


def check_against_nodal(fmu, workdir, parent, conv, zb, zt, rng, trials=5):
    m, n = len(parent), len(conv)
    sim = Sim(fmu, workdir, parameters(zb, zt)).start()
    input_names = [f"i_{p}[{k}]" for k in range(1, n + 1) for p in ("re", "im")]
    output_names = ([f"u_{p}[{k}]" for k in range(1, n + 1) for p in ("re", "im")]
                    + [f"ub_{p}[{b}]" for b in range(1, m + 1) for p in ("re", "im")]
                    + ["i0_re", "i0_im"])
    set_i = sim.writer(*input_names)
    read_u = sim.reader(*[f"u_{p}[{k}]" for k in range(1, n + 1) for p in ("re", "im")])
    read_ub = sim.reader(*[f"ub_{p}[{b}]" for b in range(1, m + 1) for p in ("re", "im")])
    try:
        for trial in range(trials):
            u0 = complex(*rng.uniform(-1.2, 1.2, 2))
            # on the system base a converter's current is about 1/N p.u.: the plant total is O(1)
            i = (rng.uniform(-1.5, 1.5, n) + 1j * rng.uniform(-1.5, 1.5, n)) * min(1.0, 3.0 / n)
            sim.set(u0_re=u0.real, u0_im=u0.imag)
            set_i(*np.column_stack([i.real, i.imag]).ravel())
            u_ref, ub_ref, i0_ref = nodal_solve(parent, conv, zb, zt, u0, i)
            u = np.array(read_u()).view(complex)
            ub = np.array(read_ub()).view(complex)
            np.testing.assert_allclose(u, u_ref, rtol=0, atol=TOL, err_msg="terminal voltages")
            np.testing.assert_allclose(ub, ub_ref, rtol=0, atol=TOL, err_msg="bus voltages")
            assert abs(complex(*sim.get("i0_re", "i0_im")) - i0_ref) < TOL
            # the network is linear: the output derivatives are the same map of the input ones
            du0 = complex(*rng.uniform(-100, 100, 2))
            di = (rng.uniform(-100, 100, n) + 1j * rng.uniform(-100, 100, n)) * min(1.0, 3.0 / n)
            fmu = sim.fmu
            vrs = [sim.vars[name].valueReference for name in ["u0_re", "u0_im"] + input_names]
            fmu.setRealInputDerivatives(vrs, [1] * len(vrs), [du0.real, du0.imag]
                                        + list(np.column_stack([di.real, di.imag]).ravel()))
            du_ref, dub_ref, di0_ref = nodal_solve(parent, conv, zb, zt, du0, di)
            out_vrs = [sim.vars[name].valueReference for name in output_names]
            d = np.array(fmu.getRealOutputDerivatives(out_vrs, [1] * len(out_vrs))).view(complex)
            scale = 100 * TOL                       # derivatives of order 100 p.u./s
            np.testing.assert_allclose(d[:n], du_ref, rtol=0, atol=scale, err_msg="du/dt")
            np.testing.assert_allclose(d[n:n + m], dub_ref, rtol=0, atol=scale, err_msg="dub/dt")
            assert abs(d[n + m] - di0_ref) < scale
            if trial % 2 == 1:
                sim.step(0.01)
    finally:
        sim.close()


def export_plant(tmp_path, parent, conv):
    from harness.export.pipeline import export

    return export(MODELICA, "GridSync.CollectorNetwork", out=tmp_path / "net.fmu",
                  overrides=overrides(topology(parent, conv)))


@pytest.mark.parametrize("fmu, parent, conv", [("CollectorNetwork_N1.fmu", [0], [1]),
                                               ("CollectorNetwork_N2.fmu", [0, 1], [1, 2])])
@pytest.mark.parametrize("seed", [0, 1])
def test_committed_network_matches_nodal_solve(tmp_path, fmu, parent, conv, seed):
    rng = np.random.default_rng(seed)
    _, _, zb, zt = random_plant(rng, len(parent), len(conv))
    check_against_nodal(FMUS / fmu, tmp_path, parent, conv, zb, zt, rng)


@pytest.mark.parametrize("seed, m, n, chain", [(3, 7, 12, 0), (4, 40, 60, 10),
                                               pytest.param(5, 300, 320, 50, marks=pytest.mark.slow)])
def test_random_radial_plant_matches_nodal_solve(tmp_path, seed, m, n, chain):
    # junction buses without converters, several converters per bus, deep and bushy parts
    rng = np.random.default_rng(seed)
    parent, conv, zb, zt = random_plant(rng, m, n, chain)
    assert len(set(conv)) < m and len(set(conv)) < n
    fmu = export_plant(tmp_path, parent, conv)
    check_against_nodal(fmu, tmp_path, parent, conv, zb, zt, rng, trials=3)


def test_zero_branch_puts_buses_together(tmp_path):
    # a zero branch impedance (allowed, and no Y-bus can take it): bus 2 is bus 1
    sim = Sim(FMUS / "CollectorNetwork_N2.fmu", tmp_path, {"Rb[2]": 0.0, "Xb[2]": 0.0}).start()
    try:
        sim.set(**{"u0_re": 1.0, "u0_im": 0.1, "i_re[1]": 0.3, "i_im[1]": -0.2, "i_re[2]": 0.5,
                   "i_im[2]": 0.4})
        assert sim.get("ub_re[2]", "ub_im[2]") == sim.get("ub_re[1]", "ub_im[1]")
    finally:
        sim.close()


def test_n2_defaults_are_the_paper_case_b(tmp_path):
    # DESIGN section 2: 4 MVA base (Z_base = 35^2/4 ohm), lines of 5 km and 50 km at
    # 0.1153 + j0.3299 ohm/km, transformers 0.004 + j0.1; bus 2 hangs from bus 1
    md = read_model_description(str(FMUS / "CollectorNetwork_N2.fmu"))
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    assert [start["bus_parent[1]"], start["bus_parent[2]"]] == [0, 1]
    assert [start["conv_bus[1]"], start["conv_bus[2]"]] == [1, 2]
    z_line = complex(0.1153, 0.3299) / (35.0 ** 2 / 4.0)
    for k, km in ((1, 5.0), (2, 50.0)):
        # the manifest records 6 significant digits
        assert complex(start[f"Rb[{k}]"], start[f"Xb[{k}]"]) == pytest.approx(km * z_line, rel=1e-5)
        assert complex(start[f"Rt[{k}]"], start[f"Xt[{k}]"]) == complex(0.004, 0.1)


def test_topology_is_structural():
    md = read_model_description(str(FMUS / "CollectorNetwork_N2.fmu"))
    kinds = {v.name: (v.causality, v.variability) for v in md.modelVariables}
    for name in ("M", "N", "bus_parent[1]", "bus_parent[2]", "conv_bus[1]", "conv_bus[2]"):
        assert kinds[name] == ("local", "constant")


@pytest.mark.parametrize("parent, conv, message", [
    ([0, 2], [1, 2], "bus_parent[m] must satisfy 0 <= bus_parent[m] < m"),
    ([0, 1], [1, 3], "conv_bus[k] must be a bus"),
])
def test_bad_topology_fails_at_export(parent, conv, message):
    from harness.errors import UserError
    from harness.export.pipeline import export

    sets = {"M": str(len(parent)), "N": str(len(conv)),
            "bus_parent": "{" + ",".join(map(str, parent)) + "}",
            "conv_bus": "{" + ",".join(map(str, conv)) + "}"}
    with pytest.raises(UserError, match="assert fails at export time: CollectorNetwork: every " +
                       message.replace("[", r"\[").replace("]", r"\]")):
        export(MODELICA, "GridSync.CollectorNetwork", out="unused.fmu", overrides=sets)
