"""Campaign definitions: expansion, seeded sampling, case identity, SCR/X-R, and the messages
for bad campaign keys (file:line, exit status 2, nothing written)."""
import math

import pytest

from cases import CASE_A
from harness.campaign.definition import draw, expand
from harness.cli import main
from harness.scenario.load import ScenarioError, load
from harness.scenario.powersystem import power_system

CAMPAIGN = """
[campaign]
workers = 1

[[campaign.grid]]
parameter = "grid.fault.residual"
values = [0.05, 0.1, 0.2]

[[campaign.grid]]
parameter = "converters.vsc1.sync_method"
values = ["srf", "ffc"]

[[campaign.random]]
parameter = "converters.vsc1.kp"
distribution = "uniform"
low = 100.0
high = 200.0
samples = 4
seed = 11

[[campaign.random]]
parameter = "grid.fault.phase_jump_deg"
distribution = "normal"
mean = 0.0
std = 10.0
low = -15.0
high = 15.0
samples = 4
seed = 12
"""


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_grid_times_samples_in_order_and_reproducible(tmp_path):
    path = write(tmp_path, CASE_A + CAMPAIGN)
    first, again = expand(load(path)), expand(load(path))
    assert len(first) == 3 * 2 * 4
    assert [c.id for c in first] == [c.id for c in again]
    assert [c.values for c in first] == [c.values for c in again]
    # first axis slowest, samples fastest; sample i is the same draw at every grid point
    assert [c.values["grid.fault.residual"] for c in first[:8]] == [0.05] * 8
    assert [c.values["converters.vsc1.sync_method"] for c in first[:8]] == ["srf"] * 4 + ["ffc"] * 4
    kp = [c.values["converters.vsc1.kp"] for c in first]
    assert kp[:4] == kp[4:8] == kp[-4:]
    assert all(100.0 <= k <= 200.0 for k in kp)
    assert all(-15.0 <= c.values["grid.fault.phase_jump_deg"] <= 15.0 for c in first)
    # the overrides reach the validated scenario
    case = first[5]
    assert case.scenario.model.converters[0].kp == case.values["converters.vsc1.kp"]
    assert case.scenario.model.converters[0].sync_method == "ffc"
    assert case.scenario.model.campaign is None
    assert len({c.id for c in first}) == len(first)


def test_other_seed_other_cases(tmp_path):
    a = expand(load(write(tmp_path, CASE_A + CAMPAIGN)))
    b = expand(load(write(tmp_path, CASE_A + CAMPAIGN.replace("seed = 11", "seed = 13"), "d.toml")))
    assert [c.values["converters.vsc1.kp"] for c in a] != [c.values["converters.vsc1.kp"] for c in b]


def test_choice_and_normal_draws():
    from harness.scenario.schema import CampaignRandom
    spec = CampaignRandom(parameter="x", distribution="choice", values=["srf", "ffc"], samples=50,
                          seed=3)
    picks = draw(spec)
    assert picks == draw(spec) and set(picks) == {"srf", "ffc"}
    spec = CampaignRandom(parameter="x", distribution="normal", mean=1.0, std=0.0, samples=3)
    assert draw(spec) == [1.0, 1.0, 1.0]


def test_case_identity_is_the_resolved_scenario(tmp_path):
    """Reordering the axes changes the order of the cases, not their identities."""
    one = CASE_A + """
[campaign]
[[campaign.grid]]
parameter = "grid.fault.residual"
values = [0.05, 0.1]
[[campaign.grid]]
parameter = "converters.vsc1.kp"
values = [100.0, 150.0]
"""
    two = one.replace('"grid.fault.residual"', '"TMP"').replace('"converters.vsc1.kp"',
                                                                  '"grid.fault.residual"')
    two = two.replace('"TMP"', '"converters.vsc1.kp"').replace("[0.05, 0.1]", "[X]") \
        .replace("[100.0, 150.0]", "[0.05, 0.1]").replace("[X]", "[100.0, 150.0]")
    a = expand(load(write(tmp_path, one, "one.toml")))
    b = expand(load(write(tmp_path, two, "two.toml")))
    assert [c.id for c in a] != [c.id for c in b]
    assert sorted(c.id for c in a) == sorted(c.id for c in b)
    # kp = 150 is the scenario's own value: the same scenario as without the override
    same = [c for c in a if c.values["converters.vsc1.kp"] == 150.0]
    assert len(same) == 2


def test_scr_and_x_r_give_the_grid_impedance(tmp_path):
    """Case A's Zg = 0.1 + j0.3 on 2 MVA is SCR 1/|Zg| = 3.1623 with X/R = 3."""
    scr = 1 / abs(complex(0.1, 0.3))
    text = CASE_A.replace("r_pu = 0.1\nx_pu = 0.3\n", f"scr = {scr!r}\nx_r = 3.0\n", 1)
    power, _ = power_system(load(write(tmp_path, text)).model)
    assert power.grid.zg == pytest.approx(complex(0.1, 0.3), rel=1e-12)
    # own base: SCR 5 on 4 MVA -> |Zg| = 0.2 p.u. on 4 MVA = 0.1 p.u. on the 2 MVA system base
    text = CASE_A.replace("r_pu = 0.1\nx_pu = 0.3\n", "scr = 5.0\nx_r = 0.0\ns_mva = 4.0\n", 1)
    power, _ = power_system(load(write(tmp_path, text, "b.toml")).model)
    assert power.grid.zg == pytest.approx(complex(0.1, 0.0), rel=1e-12)
    assert math.isclose(abs(power.grid.zg), 0.1)


@pytest.mark.parametrize("change, message", [
    (("parameter = \"grid.fault.residual\"", "paramter = \"grid.fault.residual\""),
     "{paramter}: unknown key campaign.grid[0].paramter (did you mean 'parameter'?)"),
    (("distribution = \"uniform\"", "distribution = \"beta\""),
     "{beta}: campaign.random[0].distribution: expected 'uniform', 'normal' or 'choice'"),
    (("low = 100.0\n", ""), "{[[campaign.random]]}: campaign.random[0]: distribution 'uniform' "
                            "needs low"),
    (("samples = 4\nseed = 12", "samples = 5\nseed = 12"), "{[campaign]}: campaign: every "
                                                           "[[campaign.random]] parameter needs "
                                                           "the same samples"),
    (("values = [0.05, 0.1, 0.2]", "values = [0.05, -0.1]"),
     "{[campaign]}: campaign case 8 (grid.fault.residual = -0.1"),
    (("values = [0.05, 0.1, 0.2]", "values = [0.05, 0.05]"), "{[campaign]}: campaign cases 0 and 8 "
                                                            "are the same scenario"),
])
def test_bad_campaign_keys(tmp_path, capsys, change, message):
    text = (CASE_A + CAMPAIGN).replace(*change)
    path = write(tmp_path, text)
    needle = message[1:message.index("}")]
    line = next(n for n, t in enumerate(text.splitlines(), 1) if needle in t)
    message = f"{path}:{line}" + message[message.index("}") + 1:]
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert "Traceback" not in err
    assert not out.exists()


def test_bad_override_value_names_the_key(tmp_path):
    with pytest.raises(ScenarioError) as info:
        expand(load(write(tmp_path, CASE_A + CAMPAIGN.replace(
            '"converters.vsc1.sync_method"\nvalues = ["srf", "ffc"]',
            '"converters.vsc1.sync_method"\nvalues = ["srf", "fcc"]'))))
    text = str(info.value)
    assert "campaign case 4" in text and "sync_method" in text and "'ffc'" in text


def test_sweep_and_campaign_exclude_each_other(tmp_path, capsys):
    text = CASE_A + CAMPAIGN + '\n[sweep]\nparameter = "converters.vsc1.kp"\nvalues = [1.0]\n'
    assert main(["run", str(write(tmp_path, text)), "--out", str(tmp_path / "o")]) == 2
    assert "give [sweep] or [campaign], not both" in capsys.readouterr().err


def test_case_identity_covers_the_fmus_contents(tmp_path, monkeypatch):
    """An FMU replaced under the same name gives the cases new ids (so `--resume` runs them
    again); the same bytes give the same ids; a named vendor FMU counts as well."""
    import shutil

    from harness.scenario import fingerprint
    from harness.scenario import reference as ref

    fmus = tmp_path / "fmus"
    shutil.copytree(ref.fmu_folder(), fmus)
    monkeypatch.setenv("GRIDSYNC_FMUS", str(fmus))
    text = CASE_A + """
[campaign]
[[campaign.grid]]
parameter = "grid.fault.residual"
values = [0.05, 0.1]
"""
    path = write(tmp_path, text, "c.toml")
    first = [c.id for c in expand(load(path))]
    fingerprint._installation.cache_clear()
    assert [c.id for c in expand(load(path))] == first          # same bytes, same ids
    vsc = fmus / "VSC.fmu"
    vsc.write_bytes(vsc.read_bytes() + b"\0")                   # another build, same name
    fingerprint._installation.cache_clear()
    changed = [c.id for c in expand(load(path))]
    assert not set(changed) & set(first)

    vendor = tmp_path / "vendor.fmu"                           # a converter naming its FMU
    shutil.copy(ref.fmu_folder() / "VSC.fmu", vendor)
    named = write(tmp_path, text.replace('name = "vsc1"\n', 'name = "vsc1"\nfmu = "vendor.fmu"\n', 1),
                  "named.toml")
    before = [c.id for c in expand(load(named))]
    vendor.write_bytes(vendor.read_bytes() + b"\0")
    assert not set(c.id for c in expand(load(named))) & set(before)
