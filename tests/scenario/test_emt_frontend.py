"""The EMT front end (`harness.scenario.emt`, `domain = "emt"`) against the contract, on test
doubles of the EMT FMUs (`emt_doubles.py`: descriptions only, nothing runs): the instances and
FMUs, the three-phase connections, the per-unit conversion of the new keys against numbers
worked out by hand here, the initial state, the recording defaults, and the phasor system
unchanged."""
from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

from emt_doubles import B_GCP, BB, BT, emt_fmu_folder
from harness.errors import UserError
from harness.scenario.load import load
from harness.scenario.powersystem import compile_scenario
from harness.scenario.verify import check_system
from harness.scenario import network_fmu

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
CASE_A = ROOT / "scenarios" / "case_a_ffc.toml"
CASE_B = ROOT / "scenarios" / "case_b_ffc.toml"
EMT = 'simulation.domain="emt"'


@pytest.fixture
def emt_fmus(tmp_path, monkeypatch):
    folder = emt_fmu_folder(tmp_path / "fmus")
    monkeypatch.setenv("GRIDSYNC_FMUS", str(folder))
    return folder


def compiled(path, *sets):
    loaded = load(path, [EMT, *sets])
    return loaded, check_system(loaded, compile_scenario(loaded))


def params(c, name):
    return next(comp for comp in c.system.components if comp.name == name).parameters


def test_case_a_compiles_to_the_emt_fmus_with_the_contract_connections(emt_fmus):
    _, c = compiled(CASE_A)
    assert [(x.name, x.fmu.name) for x in c.system.components] == [
        ("grid", "EMT_Grid.fmu"), ("network", "EMT_CollectorNetwork_N1.fmu"), ("vsc1", "EMT_VSC.fmu")]
    wiring = {(x.source, x.target) for x in c.system.connections}
    expected = set()
    for p in "abc":
        expected |= {(f"vsc1.i_{p}", f"network.i_{p}[1]"), (f"network.u_{p}[1]", f"vsc1.u_{p}"),
                     (f"network.i0_{p}", "grid.i_{p}".format(p=p)), (f"grid.u_{p}", f"network.u0_{p}")}
    assert wiring == expected and len(c.system.connections) == 12
    assert c.domain == "emt" and c.converters == ("vsc1",)
    # the phasor parameters keep their names and values
    g = params(c, "grid")
    assert (g["U_pre"], g["R"], g["X"], g["t_fault"], g["t_clear"], g["U_fault"]) == \
        (1.0, 0.1, 0.3, 0.2, 0.7, 0.05)
    assert g["fault_type"] == 0 and g["f_nom"] == 50.0
    v = params(c, "vsc1")
    assert v["sync_method"] == 5 and v["kp"] == 150.0


def test_the_default_step_and_recording_of_the_emt_domain(emt_fmus):
    _, c = compiled(CASE_A)
    o = c.system.options
    assert o.step == 5e-6                       # the paper's (Table I)
    assert o.output_interval == 1e-4            # the scenario's own interval
    loaded = load(CASE_A, [EMT, "simulation.step=5e-6"])
    raw = dict(loaded.raw)
    del raw["simulation"]["output"]
    from harness.scenario.load import LoadedScenario, validate
    again = LoadedScenario(loaded.path, loaded.text, raw, validate(raw, loaded.path))
    assert compile_scenario(again).system.options.output_interval == 1e-4   # EMT_INTERVAL
    # a given step stays if it is a whole number of the models' steps; the phasor default is
    # unchanged
    assert compiled(CASE_A, "simulation.step=2e-5")[1].system.options.step == 2e-5
    with pytest.raises(UserError, match=r"case_a_ffc.toml:\d+: simulation.step: 2e-06 s is not "
                                        r"a whole multiple of the network model's h = 5e-06 s"):
        compiled(CASE_A, "simulation.step=2e-6")
    assert load(CASE_A).model.simulation.step == 50e-6


def test_without_charging_the_fmus_default_capacitors_are_used(emt_fmus):
    _, c = compiled(CASE_A)
    assert params(c, "grid")["B_gcp"] == B_GCP
    assert params(c, "network")["Bb[1]"] == BB and params(c, "network")["Bt[1]"] == BT


def test_line_charging_in_per_unit_half_at_each_end(emt_fmus):
    """Case B (4 MVA base, 35 kV: Z_base = 306.25 ohm), lines of 5 km and 50 km at 200 nF/km:
    B' = 2 pi 50 * 200e-9 = 6.2832e-5 S/km, so 0.096211 p.u. and 0.96211 p.u. for the lines;
    the GCP gets half the first, bus 1 half of each, bus 2 half the second."""
    _, c = compiled(CASE_B, "branches.*.c_nf_per_km=200.0")
    b1 = 5 * 2 * math.pi * 50 * 200e-9 * 35.0 ** 2 / 4.0
    b2 = 10 * b1
    n = params(c, "network")
    assert params(c, "grid")["B_gcp"] == pytest.approx(b1 / 2, rel=1e-12)
    assert n["Bb[1]"] == pytest.approx(b1 / 2 + b2 / 2, rel=1e-12)
    assert n["Bb[2]"] == pytest.approx(b2 / 2, rel=1e-12)
    assert n["Bt[1]"] == n["Bt[2]"] == BT
    # the same charging as a susceptance per km
    _, same = compiled(CASE_B, f"branches.*.b_us_per_km={2 * math.pi * 50 * 200e-3}")
    assert params(same, "network")["Bb[1]"] == pytest.approx(n["Bb[1]"], rel=1e-12)


def test_an_ag_fault_through_r_ohm(emt_fmus):
    """10 ohm at the GCP, whose level is the 35 kV of the line from it: 10 / 612.5 p.u."""
    loaded = load(CASE_A, [EMT])
    raw = loaded.raw
    raw["grid"]["fault"] = {"start": 0.2, "clear": 0.7, "type": "ag", "r_ohm": 10.0}
    from harness.scenario.load import LoadedScenario, validate
    ag = LoadedScenario(loaded.path, loaded.text, raw, validate(raw, loaded.path))
    g = params(compile_scenario(ag), "grid")
    assert g["fault_type"] == 1 and g["R_fault"] == pytest.approx(10.0 / 612.5, rel=1e-12)
    assert g["U_fault"] == 1.0                   # the source stays at its pre-fault voltage


def test_the_initial_state_is_the_charged_steady_state(emt_fmus):
    """Case A by hand: E = 1 behind Zg, B_gcp at the GCP, the line to bus A with Bb there, the
    transformer to the terminal with Bt, the converter injecting 1 p.u. along its PLL d axis.
    A dense 3-node solve for the PLL angle found by fixed point, independent of the tree code."""
    _, c = compiled(CASE_A)
    g, n, v = params(c, "grid"), params(c, "network"), params(c, "vsc1")
    zg, zb, zt = 0.1 + 0.3j, complex(n["Rb[1]"], n["Xb[1]"]), complex(n["Rt[1]"], n["Xt[1]"])
    delta = 0.0
    for _ in range(200):
        i = cmath.exp(1j * delta)
        y = np.array([[1 / zg + 1 / zb + 1j * B_GCP, -1 / zb, 0],
                      [-1 / zb, 1 / zb + 1 / zt + 1j * BB, -1 / zt],
                      [0, -1 / zt, 1 / zt + 1j * BT]])
        u = np.linalg.solve(y, np.array([1 / zg, 0, i]))
        delta = cmath.phase(u[2])
    assert v["delta0"] == pytest.approx(delta, abs=1e-9)
    assert complex(g["u_init_re"], g["u_init_im"]) == pytest.approx(u[0], abs=1e-9)
    assert complex(n["ub_init_re[1]"], n["ub_init_im[1]"]) == pytest.approx(u[1], abs=1e-9)
    assert complex(n["u_init_re[1]"], n["u_init_im[1]"]) == pytest.approx(u[2], abs=1e-9)
    # inductor currents: towards the GCP through the line and the transformer, into the source
    assert complex(n["it_init_re[1]"], n["it_init_im[1]"]) == pytest.approx((u[2] - u[1]) / zt, abs=1e-9)
    assert complex(n["ib_init_re[1]"], n["ib_init_im[1]"]) == pytest.approx((u[1] - u[0]) / zb, abs=1e-9)
    assert complex(g["ig_init_re"], g["ig_init_im"]) == pytest.approx((u[0] - 1.0) / zg, abs=1e-9)


def test_a_plant_records_the_gcp_phases_by_default(emt_fmus, tmp_path):
    text = CASE_A.read_text()
    plant = tmp_path / "plant.toml"
    feeder = ('\n[[feeders]]\nname = "F"\nfrom = "A"\ncount = 20\nfirst_km = 1.0\nspacing_km = 0.5\n'
              'r_ohm_per_km = 0.1153\nx_ohm_per_km = 0.3299\nc_nf_per_km = 250.0\n'
              'converter = { rating_mw = 2.0, transformer = { r_pu = 0.002, x_pu = 0.05 }, '
              'i_normal = { d = 0.05, q = 0.0 }, i_fault = { d = 0.0, q = -0.05 } }\n')
    plant.write_text(text.replace("[simulation]", feeder + "\n[simulation]"))
    exported = []
    def fake_export(topo, source, target, model):
        exported.append(model)
        from emt_doubles import emt_network
        target.parent.mkdir(parents=True, exist_ok=True)
        return emt_network(target, len(topo[0]), len(topo[1]))
    monkey = pytest.MonkeyPatch()
    monkey.setattr(network_fmu, "export_network", fake_export)
    monkey.setenv("GRIDSYNC_CACHE", str(tmp_path / "cache"))
    try:
        loaded = load(plant, [EMT])
        c = compile_scenario(loaded)
    finally:
        monkey.undo()
    assert exported == ["GridSync.EMT.CollectorNetwork"]
    assert c.system.options.outputs[:3] == ("grid.u_a", "grid.u_b", "grid.u_c")
    n = params(c, "network")
    # the feeder's lines: 250 nF/km at 35 kV on 2 MVA; bus F_1 has half of its 1 km line and
    # half of the 0.5 km line to F_2
    b_km = 2 * math.pi * 50 * 250e-9 * 35.0 ** 2 / 2.0
    assert n["Bb[2]"] == pytest.approx(b_km * (1.0 + 0.5) / 2, rel=1e-12)
    assert n["Bb[21]"] == pytest.approx(b_km * 0.5 / 2, rel=1e-12)


def test_the_phasor_system_is_unchanged_by_the_emt_keys():
    """Default domain: the phasor FMUs and connections; charging only noted."""
    loaded = load(CASE_B, ["branches.*.c_nf_per_km=200.0"])
    c = compile_scenario(loaded)
    assert [x.fmu.name for x in c.system.components] == ["Grid.fmu", "CollectorNetwork_N2.fmu",
                                                         "VSC.fmu", "VSC.fmu"]
    assert all(x.source.endswith(("_re", "_im", "]")) for x in c.system.connections)
    assert any("phasor network neglects it" in note for note in c.notes)
    plain = compile_scenario(load(CASE_B))
    assert plain.system == c.system



def test_the_damping_resistances_enter_the_initial_state(emt_fmus):
    """A terminal capacitor in series with Rdt (given here; the doubles have none) is the shunt
    j Bt / (1 + j Bt Rdt) of the steady state: the transformer current is the converter's
    minus that shunt's."""
    _, c = compiled(CASE_A, "network.parameters.Rdt[1]=5.0")
    n, v = params(c, "network"), params(c, "vsc1")
    ut = complex(n["u_init_re[1]"], n["u_init_im[1]"])
    it = complex(n["it_init_re[1]"], n["it_init_im[1]"])
    i_conv = cmath.exp(1j * v["delta0"])       # i_d = 1 p.u. on the PLL's d axis
    assert it == pytest.approx(i_conv - 1j * BT / (1 + 1j * BT * 5.0) * ut, abs=1e-12)


def test_the_source_elements_give_the_scenarios_impedance_at_f_nom():
    """On the committed EMT Grid (R_p = 30 in series with X_p = 300 by default): its source
    branch is R + (j X || (R_p - j X_p)), and the front end chooses R and X so that its
    impedance at f_nom is the scenario's 0.1 + j 0.3 (the damper adds X^2 R_p/(R_p^2 + X_p^2)
    = 3e-5 p.u. of resistance there; with R_p alone, X_p = 0, X^2/R_p = 0.003, 3 % of Case A's
    offset term); the initial state is then that of a source without damping branch."""
    _, plain = compiled(CASE_A, "grid.parameters.R_p=1e12")
    for x_p, dr in ((300.0, 0.09 * 30 / (30 ** 2 + 300 ** 2)), (0.0, 0.003)):
        _, c = compiled(CASE_A, f"grid.parameters.X_p={x_p}")
        g = params(c, "grid")
        zd = complex(30.0, -x_p)
        z = g["R"] + 1j * g["X"] * zd / (zd + 1j * g["X"])
        assert z == pytest.approx(0.1 + 0.3j, abs=1e-12)
        assert g["R"] == pytest.approx(0.1 - dr, rel=1e-2)     # X^2 R_p/|Z_d|^2 to first order
        for key in ("u_init_re", "u_init_im", "ig_init_re", "ig_init_im"):
            assert g[key] == pytest.approx(params(plain, "grid")[key], abs=1e-12)


@pytest.mark.parametrize("r_p, x_p, says", [
    (0.5, 0, "it needs R_p/(R_p^2 + X_p^2) <= 1/(2 X) = 1.66667"),   # R_p || j X tops out at R_p/2
    (0.7, 0, "is below the 0.169722"),                                  # it would need R < 0
    (0.5, 0.3, "raise [grid] parameters.X_p or R_p")])
def test_a_damping_branch_that_cannot_give_the_impedance_is_refused(r_p, x_p, says):
    with pytest.raises(UserError, match=r"grid: .*") as exc:
        compiled(CASE_A, f"grid.parameters.R_p={r_p}", f"grid.parameters.X_p={x_p}")
    assert says in str(exc.value)
