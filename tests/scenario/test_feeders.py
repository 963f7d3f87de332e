"""`[[feeders]]`: expanded into the buses, lines and converters scenarios/README.md says."""
import pytest

from cases import write
from harness.errors import UserError
from harness.scenario.load import load
from harness.scenario.powersystem import power_system
from harness.scenario.topology import expand_feeders

# p.u. conversions are a few multiplications: 1e-12 relative is round-off only
REL = 1e-12

CONVERTER = ('converter = { rating_mw = 2.0, transformer = { r_pu = 0.002, x_pu = 0.05 }, '
             'i_normal = { d = 1.0, q = 0.0 }, i_fault = { d = 0.0, q = -1.0 }, '
             'sync_method = "ffc", kp = 120.0 }')

PLANT = f"""\
[system]
s_base_mva = 12.0

[grid]
r_pu = 0.01
x_pu = 0.1

[[nodes]]
name = "MV"
kv = 35.0

[[branches]]
from = "GCP"
to = "MV"
r_pu = 0.005
x_pu = 0.1
s_mva = 30.0

[[feeders]]
name = "F1"
from = "MV"
count = 3
first_km = 2.0
spacing_km = 0.5
r_ohm_per_km = 0.1153
x_ohm_per_km = 0.3299
{CONVERTER}

[[feeders]]
name = "F2"
from = "MV"
count = 2
first_km = 4.0
spacing_km = 1.5
r_ohm_per_km = 0.2
x_ohm_per_km = 0.1
kv = 35.0
{CONVERTER}

[[converters]]
name = "bess"
node = "MV"
rating_mva = 1.0
transformer = {{ r_pu = 0.01, x_pu = 0.06 }}
i_normal = {{ d = 0.0, q = 0.5 }}
i_fault = {{ d = 0.0, q = -1.0 }}

[simulation]
stop = 1.0
"""


def test_feeders_expand_as_documented(tmp_path):
    sc = load(write(tmp_path, PLANT)).model
    layout = expand_feeders(sc)
    names = ["F1_1", "F1_2", "F1_3", "F2_1", "F2_2"]
    assert [n.name for n in layout.nodes] == ["MV", *names]
    assert [n.kv for n in layout.nodes] == [35.0] * 6          # F1 takes the level of MV
    lines = [(b.from_, b.to, b.length_km) for b in layout.branches[1:]]
    assert lines == [("MV", "F1_1", 2.0), ("F1_1", "F1_2", 0.5), ("F1_2", "F1_3", 0.5),
                     ("MV", "F2_1", 4.0), ("F2_1", "F2_2", 1.5)]
    convs = layout.converters
    assert [(c.name, c.node) for c in convs] == [("bess", "MV")] + [(n, n) for n in names]
    for c in convs[1:]:
        assert (c.rating, c.sync_method, c.kp, c.transformer.x_pu) == (2.0, "ffc", 120.0, 0.05)
    assert layout.branch_labels[2] == "feeders[0] (F1), branch 2"


def test_feeder_plant_in_per_unit(tmp_path):
    power, convs = power_system(load(write(tmp_path, PLANT)).model)
    assert power.bus_names == ("MV", "F1_1", "F1_2", "F1_3", "F2_1", "F2_2")
    assert power.bus_parent == (0, 1, 2, 3, 1, 5)
    assert power.conv_bus == (1, 2, 3, 4, 5, 6)
    z_base = 35.0 ** 2 / 12.0
    f1, f2 = complex(0.1153, 0.3299) / z_base, complex(0.2, 0.1) / z_base
    assert power.zb == pytest.approx(((0.005 + 0.1j) * 12 / 30, 2 * f1, 0.5 * f1, 0.5 * f1,
                                      4 * f2, 1.5 * f2), rel=REL)
    # each turbine transformer on its 2 MVA rating, the bess' on its 1 MVA
    assert power.zt == pytest.approx(((0.01 + 0.06j) * 12,) + ((0.002 + 0.05j) * 6,) * 5, rel=REL)
    assert power.converters[1].i_fault == pytest.approx(-1j * 2 / 12, rel=REL)
    assert [c.name for c in convs] == [c.name for c in power.converters]


def test_feeder_names_must_not_collide(tmp_path):
    text = PLANT.replace('name = "bess"', 'name = "F2_2"')
    with pytest.raises(UserError, match="instance names must be unique; repeated: F2_2"):
        load(write(tmp_path, text))
    text = PLANT.replace('name = "MV"\nkv = 35.0', 'name = "MV"\nkv = 35.0\n\n[[nodes]]\n'
                         'name = "F1_2"')
    with pytest.raises(UserError, match=r"feeders\[0\] \(F1\), bus 2: node 'F1_2' is defined twice"):
        power_system(load(write(tmp_path, text)).model)


def test_feeder_errors_name_the_line(tmp_path):
    text = PLANT.replace('from = "MV"\ncount = 2', 'from = "MVV"\ncount = 2')
    from harness.scenario.powersystem import compile_scenario
    with pytest.raises(UserError) as info:
        compile_scenario(load(write(tmp_path, text)), export_missing=False)
    line = [i for i, l in enumerate(text.splitlines(), 1) if l == "[[feeders]]"][1]
    assert str(info.value).startswith(f"{tmp_path / 'case.toml'}:{line}: feeders[1] (F2), "
                                      "branch 1: unknown node 'MVV' (did you mean 'MV'?)")
    text = PLANT.replace('sync_method = "ffc", kp', 'name = "x", kp', 1)
    with pytest.raises(UserError, match=r"unknown key feeders\[0\]\('F1'\)\.converter\.name"):
        load(write(tmp_path, text))
    text = PLANT.replace("rating_mw = 2.0", "rating_mw = 2.0, rating_mva = 2.0", 1)
    with pytest.raises(UserError, match="converter: give exactly one of rating_mva or rating_mw"):
        load(write(tmp_path, text))
    with pytest.raises(UserError, match=r"feeders\[0\]\('F1'\)\.count"):
        load(write(tmp_path, PLANT.replace("count = 3", "count = 0")))


def test_large_plant_records_the_plant_signals(tmp_path):
    from pathlib import Path

    from harness.scenario.powersystem import LARGE_PLANT, PLANT_INTERVAL, PLANT_SIGNALS, \
        compile_scenario
    text = PLANT.replace("count = 3", f"count = {LARGE_PLANT}")
    compiled = compile_scenario(load(write(tmp_path, text)), network_fmu=Path("net.fmu"))
    opts = compiled.system.options
    n = LARGE_PLANT + 3
    assert compiled.default_outputs and len(opts.outputs) == 2 + n * len(PLANT_SIGNALS)
    assert opts.outputs[:3] == ("grid.u_re", "grid.u_im", "bess.f_pll")
    assert opts.output_interval == PLANT_INTERVAL
    assert any(f"plant of {n} converters" in note for note in compiled.notes)
    # what the scenario says wins
    text += '\n[simulation.output]\ninterval = 1e-4\nvariables = ["*.f_pll"]\n'
    compiled = compile_scenario(load(write(tmp_path, text)), network_fmu=Path("net.fmu"))
    assert not compiled.default_outputs
    assert compiled.system.options.outputs == ("*.f_pll",)
    assert compiled.system.options.output_interval == 1e-4
    # below the threshold: every output, every step, as before
    compiled = compile_scenario(load(write(tmp_path, PLANT)), network_fmu=Path("net.fmu"))
    assert compiled.system.options.outputs == () and compiled.system.options.output_interval is None
