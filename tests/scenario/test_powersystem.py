"""The power-system front end: p.u. conversion against hand computation, the bus tree
(junction buses, several converters per bus, loops, `[[feeders]]`)."""
import math

import numpy as np
import pytest

from cases import CASE_A, CASE_B, write
from harness.errors import UserError
from harness.scenario.load import load
from harness.scenario.powersystem import compile_scenario, power_system

# The conversions are a few multiplications: agreement to 1e-12 relative is round-off only.
REL = 1e-12


def ps(tmp_path, text):
    return power_system(load(write(tmp_path, text)).model)[0]


def test_case_a_line_in_pu(tmp_path):
    power = ps(tmp_path, CASE_A)
    z_base = 35.0 ** 2 / 2.0                        # ohm: kV^2 / MVA on the 2 MVA system base
    assert z_base == 612.5
    expected = 5 * complex(0.1153, 0.3299) / z_base
    assert power.zb[0] == pytest.approx(expected, rel=REL)
    assert power.zb[0] == pytest.approx(0.000941224 + 0.002693061j, abs=1e-9)   # by hand
    assert power.zt == (0.002 + 0.05j,)             # transformer on its own 2 MVA = system base
    assert power.grid.zg == 0.1 + 0.3j
    assert (power.bus_parent, power.conv_bus, power.bus_names) == ((0,), (1,), ("A",))
    c = power.converters[0]
    assert (c.i_normal, c.i_fault) == (1 + 0j, -1j)


def test_case_a_offset_term_is_the_papers(tmp_path):
    power = ps(tmp_path, CASE_A)
    z_sum = power.grid.zg + power.zb[0] + power.zt[0]
    a = (z_sum * power.converters[0].i_fault).imag   # eq. 12 with aligned frames
    assert a == pytest.approx(-0.1029, abs=5e-5)     # Table II, 4 digits


def test_case_b_bases_and_offsets(tmp_path):
    power = ps(tmp_path, CASE_B)
    z_base = 35.0 ** 2 / 4.0
    z1, z2 = 5 * complex(0.1153, 0.3299) / z_base, 50 * complex(0.1153, 0.3299) / z_base
    assert power.zb == pytest.approx((z1, z2), rel=REL)
    # 0.002 + j0.05 on 2 MVA is 0.004 + j0.1 on the 4 MVA system base (DESIGN section 2)
    assert power.zt == pytest.approx((0.004 + 0.1j, 0.004 + 0.1j), rel=REL)
    assert (power.bus_parent, power.conv_bus) == ((0, 1), (1, 2))
    assert [c.i_fault for c in power.converters] == [-0.5j, -0.5j]   # 1 p.u. of 2 MVA on 4 MVA
    zg = power.grid.zg
    z = np.array([[zg + z1 + power.zt[0], zg + z1],
                  [zg + z1, zg + z1 + z2 + power.zt[1]]])
    a = (z @ np.array([-0.5j, -0.5j])).imag
    assert a == pytest.approx([-0.1039, -0.1133], abs=5e-5)         # Table II


def test_ohm_and_own_base_forms(tmp_path):
    text = CASE_A.replace("length_km = 5.0\nr_ohm_per_km = 0.1153\nx_ohm_per_km = 0.3299",
                          "r_ohm = 0.5765\nx_ohm = 1.6495")
    assert ps(tmp_path, text).zb[0] == pytest.approx(complex(0.5765, 1.6495) / 612.5, rel=REL)
    text = CASE_A.replace("length_km = 5.0\nr_ohm_per_km = 0.1153\nx_ohm_per_km = 0.3299",
                          "r_pu = 0.01\nx_pu = 0.02\ns_mva = 10.0")
    assert ps(tmp_path, text).zb[0] == pytest.approx(complex(0.01, 0.02) * 2 / 10, rel=REL)
    text = CASE_A.replace("x_pu = 0.3\n", "x_pu = 0.3\ns_mva = 100.0\n", 1)
    assert ps(tmp_path, text).grid.zg == pytest.approx((0.1 + 0.3j) * 2 / 100, rel=REL)


def test_converter_rating_scales_currents_and_transformer(tmp_path):
    text = CASE_A.replace("rating_mw = 2.0", "rating_mva = 1.0\ni_max = 1.2")
    power = ps(tmp_path, text)
    c = power.converters[0]
    assert c.i_normal == 0.5 and c.i_fault == -0.5j
    assert c.parameters["I_max"] == pytest.approx(0.6, rel=REL)
    assert power.zt[0] == pytest.approx((0.002 + 0.05j) * 2.0, rel=REL)   # 1 MVA own base


def test_missing_voltage_base(tmp_path):
    with pytest.raises(UserError, match=r"branches\[0\] \(GCP - A\): an ohmic impedance needs a "
                                        "voltage base"):
        ps(tmp_path, CASE_A.replace("kv = 35.0\n", ""))


def test_voltage_levels_disagree(tmp_path):
    text = CASE_A.replace('[[nodes]]\nname = "A"', '[[nodes]]\nname = "GCP"\nkv = 110.0\n'
                          '[[nodes]]\nname = "A"')
    with pytest.raises(UserError, match="110.0 kV and 35.0 kV"):
        ps(tmp_path, text)


def test_unknown_node_suggests(tmp_path):
    with pytest.raises(UserError, match="unknown node 'AA'.*did you mean 'A'"):
        ps(tmp_path, CASE_A.replace('node = "A"', 'node = "AA"'))
    with pytest.raises(UserError, match=r"branches\[0\]: unknown node 'Gcp'.*'GCP'"):
        ps(tmp_path, CASE_A.replace('from = "GCP"', 'from = "Gcp"'))


BRANCH = '[[branches]]\nfrom = "{a}"\nto = "{b}"\nr_pu = {r}\nx_pu = {x}\n'


def converter(name, node):
    return (f'[[converters]]\nname = "{name}"\nnode = "{node}"\nrating_mva = 2.0\n'
            'transformer = { r_pu = 0.002, x_pu = 0.05 }\n'
            'i_normal = { d = 1.0, q = 0.0 }\ni_fault = { d = 0.0, q = -1.0 }\n')


def tree(nodes, branches, converters):
    head = CASE_A.split("[[nodes]]")[0]
    body = "".join(f'[[nodes]]\nname = "{n}"\n' for n in nodes)
    body += "".join(BRANCH.format(a=a, b=b, r=r, x=x) for a, b, r, x in branches)
    body += "".join(converter(c, n) for c, n in converters)
    return head + body + "[simulation]\nstop = 1.0\n"


def test_two_converters_on_one_bus(tmp_path):
    power = ps(tmp_path, tree(["A"], [("GCP", "A", 0.01, 0.02)], [("c1", "A"), ("c2", "A")]))
    assert (power.bus_parent, power.zb, power.conv_bus) == ((0,), (0.01 + 0.02j,), (1, 1))
    assert power.zt == (0.002 + 0.05j, 0.002 + 0.05j)


def test_bus_without_converter_in_series_stays_a_bus(tmp_path):
    power = ps(tmp_path, tree(["M", "A"], [("GCP", "M", 0.01, 0.02), ("M", "A", 0.03, 0.04)],
                              [("c1", "A")]))
    assert (power.bus_names, power.bus_parent, power.conv_bus) == (("M", "A"), (0, 1), (2,))
    assert power.zb == pytest.approx((0.01 + 0.02j, 0.03 + 0.04j), rel=REL)


def test_junction_buses_and_depth_first_numbering(tmp_path):
    # GCP - J, J - A - C, J - B - D: the junction J has no converter; buses are numbered
    # depth first (a feeder's buses consecutive), parents before children
    text = tree(["J", "A", "B", "C", "D"],
                [("GCP", "J", 0.01, 0.02), ("J", "A", 0.03, 0.04), ("J", "B", 0.05, 0.06),
                 ("A", "C", 0.01, 0.01), ("B", "D", 0.01, 0.01)],
                [("c2", "C"), ("c4", "D"), ("c1", "A")])
    power = ps(tmp_path, text)
    assert power.bus_names == ("J", "A", "C", "B", "D")
    assert power.bus_parent == (0, 1, 2, 1, 4)
    assert power.conv_bus == (3, 5, 2)
    assert [c.name for c in power.converters] == ["c2", "c4", "c1"]
    assert power.zb == pytest.approx((0.01 + 0.02j, 0.03 + 0.04j, 0.01 + 0.01j, 0.05 + 0.06j,
                                      0.01 + 0.01j), rel=REL)


def test_converter_at_the_gcp_gets_its_own_bus(tmp_path):
    power = ps(tmp_path, tree(["A"], [("GCP", "A", 0.01, 0.02)], [("c1", "GCP"), ("c2", "A")]))
    assert (power.bus_names, power.bus_parent, power.zb) == (("GCP", "A"), (0, 0),
                                                             (0j, 0.01 + 0.02j))
    assert power.conv_bus == (1, 2)


def test_loop_is_refused_naming_its_buses_and_line(tmp_path):
    text = tree(["A", "B", "C"], [("GCP", "A", 0.01, 0.02), ("A", "B", 0.01, 0.02),
                                  ("B", "C", 0.01, 0.02), ("C", "A", 0.01, 0.02)], [("c1", "B")])
    with pytest.raises(UserError) as info:
        compile_scenario(load(write(tmp_path, text)), export_missing=False)
    lines = [i for i, l in enumerate(text.splitlines(), 1) if l == "[[branches]]"]
    message = str(info.value)
    # the branch found to close the loop depends on the search order; its line is named
    i = int(message.split(": branches[")[1][0])
    assert i in (2, 3)
    assert message.startswith(f"{tmp_path / 'case.toml'}:{lines[i]}: branches[{i}] ")
    assert "closes a loop through the buses " in message
    ring = message.split("through the buses ")[1].split(";")[0].split(" - ")
    assert ring[0] == ring[-1] and sorted(ring[:-1]) == ["A", "B", "C"]
    # a loop through the grid-connection point, and two parallel branches
    with pytest.raises(UserError, match=r"closes a loop through the buses (A - GCP - B - A|"
                                        r"B - GCP - A - B)"):
        ps(tmp_path, tree(["A", "B"], [("GCP", "A", 0.01, 0.02), ("A", "B", 0.01, 0.02),
                                       ("B", "GCP", 0.01, 0.02)], [("c1", "B")]))
    with pytest.raises(UserError, match=r"branches\[1\] \(GCP - A\) closes a loop through "
                                        r"the buses (GCP - A - GCP|A - GCP - A)"):
        ps(tmp_path, tree(["A"], [("GCP", "A", 0.01, 0.02), ("GCP", "A", 0.01, 0.02)],
                          [("c1", "A")]))


def test_island(tmp_path):
    with pytest.raises(UserError, match="no path to the grid-connection point"):
        ps(tmp_path, tree(["A", "B"], [("GCP", "A", 0.01, 0.02)], [("c1", "A"), ("c2", "B")]))


def test_system_of_case_b(tmp_path):
    compiled = compile_scenario(load(write(tmp_path, CASE_B)), export_missing=False)
    system = compiled.system
    names = [c.name for c in system.components]
    assert names == ["grid", "network", "vsc1", "vsc2"]
    edges = {(c.source, c.target) for c in system.connections}
    for k, v in ((1, "vsc1"), (2, "vsc2")):
        for p in ("re", "im"):
            assert (f"{v}.i_{p}", f"network.i_{p}[{k}]") in edges
            assert (f"network.u_{p}[{k}]", f"{v}.u_{p}") in edges
    assert ("network.i0_re", "grid.i_re") in edges and ("grid.u_im", "network.u0_im") in edges
    assert len(edges) == 12
    net = system.components[1].parameters
    # the topology (bus 2 behind bus 1) is structural, in the FMU; only impedances are set
    assert "parent[2]" not in net and net["Xt[2]"] == pytest.approx(0.1, rel=REL)
    assert net["Xb[2]"] == pytest.approx(50 * 0.3299 / (35.0 ** 2 / 4.0), rel=REL)
    grid = system.components[0].parameters
    assert (grid["t_fault"], grid["t_clear"], grid["U_fault"], grid["Z_change"]) == \
        (0.2, 0.7, 0.05, False)
    vsc2 = system.components[3]
    assert vsc2.steady_state == ("delta0", "u_q")
    assert vsc2.parameters["iq_fault"] == -0.5 and vsc2.parameters["x0"] == 0.0
    assert system.options.stop == 1.0 and system.options.coupling == "gauss-seidel"


def test_steady_state_guess_is_the_terminal_voltage_angle(tmp_path):
    compiled = compile_scenario(load(write(tmp_path, CASE_A)), export_missing=False)
    delta0 = compiled.system.components[2].parameters["delta0"]
    power = compiled.power
    z = power.grid.zg + power.zb[0] + power.zt[0]
    # at rest u_q = 0: U = E + Z i e^{j delta} with angle(U) = delta; check the fixed point
    u = 1.0 + z * power.converters[0].i_normal * complex(math.cos(delta0), math.sin(delta0))
    assert math.atan2(u.imag, u.real) == pytest.approx(delta0, abs=1e-9)


def test_topology_errors_name_the_line(tmp_path):
    text = CASE_A.replace('from = "GCP"', 'from = "Gcp"')
    with pytest.raises(UserError) as info:
        compile_scenario(load(write(tmp_path, text)), export_missing=False)
    line = next(i for i, l in enumerate(text.splitlines(), 1) if l == "[[branches]]")
    assert str(info.value).startswith(f"{tmp_path / 'case.toml'}:{line}: branches[0]: unknown node")


def test_fault_impedance_phase_jump_and_frequency_offset(tmp_path):
    text = CASE_A.replace("residual = 0.05", "residual = 0.05\nphase_jump_deg = -30.0\n"
                                             "r_pu = 0.2\nx_pu = 0.6")
    text = text.replace("x_pu = 0.3\n", "x_pu = 0.3\nfreq_offset_hz = 0.5\n", 1)
    compiled = compile_scenario(load(write(tmp_path, text)), export_missing=False)
    grid = compiled.system.components[0].parameters
    assert grid["Z_change"] is True and (grid["R_fault"], grid["X_fault"]) == (0.2, 0.6)
    assert grid["phase_jump"] == pytest.approx(-math.pi / 6, rel=REL)
    assert grid["df"] == 0.5
    assert compiled.power.grid.fault.zg_fault == 0.2 + 0.6j
    # the PLL integrator starts at rest on a grid 0.5 Hz off nominal: x0 = 2 pi df (rad/s)
    assert compiled.system.components[2].parameters["x0"] == pytest.approx(math.pi, rel=REL)


def test_no_fault_never_opens_the_window(tmp_path):
    text = CASE_A.replace("[grid.fault]\nstart = 0.2\nclear = 0.7\nresidual = 0.05\n", "")
    compiled = compile_scenario(load(write(tmp_path, text)), export_missing=False)
    grid = compiled.system.components[0].parameters
    assert compiled.power.grid.fault is None
    assert grid["t_fault"] > 1e20 and grid["U_fault"] == 1.0 and grid["Z_change"] is False


def test_current_base_of_si_units():
    from harness.scenario.schema import Units
    # amplitude-invariant peak phasors: S = 3/2 V I; rms phase phasors: S = 3 V I
    assert Units(v_base=563.38, s_base=2e6).current_base(1.0) == pytest.approx(2e6 / (1.5 * 563.38))
    assert Units(v_base=398.4, s_base=2e6, phasor="rms").current_base(1.0) == \
        pytest.approx(2e6 / (3 * 398.4))
    assert Units(v_base=563.38).current_base(4e6) == pytest.approx(4e6 / (1.5 * 563.38))
    assert Units(v_base=563.38, i_base=100.0).current_base(4e6) == 100.0
