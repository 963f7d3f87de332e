"""`cosim check` and `cosim run` probe an EMT converter on an ideal abc source: the wrapped
test controller passes; maps with the phases b and c swapped, kV against V, or peak against
RMS are caught by `cosim check` and refused by `cosim run`, each naming the map's keys."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from realcode_example import MAP  # noqa: E402
from test_case_a_dll import EMT, dll_scenario  # noqa: E402

from harness.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PORTS = ["--ports", "id_normal=IdNormal", "iq_normal=IqNormal", "id_fault=IdFault",
         "iq_fault=IqFault", "kp=KpPLL", "ki=KiPLL", "sync_method=SyncMethod"]
GOOD = MAP.read_text()
#: a wrong map: (lines replaced, what the probe says, the key it names)
WRONG = {
    "acb": ({'Vb = "u_b"': 'Vb = "u_c"', 'Vc = "u_c"': 'Vc = "u_b"'},
            "it sees the voltage acb", "Vb = u_c, Vc = u_b"),
    "kV against V": ({f'V{p} = "u_{p.lower()}"': f'V{p} = {{ signal = "u_{p.lower()}", unit = "V" }}'
                      for p in "abc"},
                     "u_mag = 1000 p.u. on a 1 p.u. source: kV against V", "[inputs] Va = u_a"),
    "peak against RMS": ({'u_mag = "Umag"': 'u_mag = { signal = "Umag", scale = "rms" }'},
                         "peak against RMS (a factor sqrt(2))", "[inputs] Va = u_a"),
}


def _wrap(folder: Path, dll: Path, replace: dict[str, str]) -> Path:
    text = GOOD
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    (folder / "map.toml").write_text(text)
    out = folder / "Vendor.fmu"
    assert main(["wrap-dll", str(dll), "--map", str(folder / "map.toml"), "-o", str(out)]) == 0
    return out


def test_check_passes_the_wrapped_controller(gfl_fmu, capsys):
    assert main(["check", str(gfl_fmu), "--role", "converter", *PORTS]) == 0
    out = capsys.readouterr().out
    assert "fits the converter role" in out
    assert "current: 1.0000 p.u. positive sequence" in out
    assert "PLL locked: f_pll = 50.0000 Hz" in out


def test_check_takes_the_ports_from_the_fmus_wrap_map(gfl_fmu, capsys):
    """No --ports, no --scenario: the map kept in the FMU says the contract ports ([ports])."""
    assert main(["check", str(gfl_fmu), "--role", "converter"]) == 0
    out = capsys.readouterr().out
    assert "(ports from the FMU's wrap map)" in out
    assert "fits the converter role" in out
    assert "current: 1.0000 p.u. positive sequence" in out


def test_check_passes_the_emt_reference_vsc(capsys):
    assert main(["check", str(ROOT / "fmus" / "EMT_VSC.fmu"), "--role", "converter"]) == 0
    out = capsys.readouterr().out
    assert "fits the converter role" in out
    # the feedthrough line names the EMT contract's current ports, not the phasor ones
    assert "i_a, i_b, i_c depend on no input" in out
    assert "i_re" not in out


@pytest.mark.parametrize("case", list(WRONG))
def test_a_wrong_map_is_caught_by_check_and_refused_by_run(tmp_path, gfl_dll, capsys, case):
    replace, says, key = WRONG[case]
    fmu = _wrap(tmp_path, gfl_dll, replace)
    capsys.readouterr()
    assert main(["check", str(fmu), "--role", "converter", *PORTS]) == 1
    out = capsys.readouterr().out
    assert says in out and "fix:" in out and key in out, out
    rc = main(["run", str(dll_scenario(tmp_path, fmu)), "--quiet", "--set", EMT,
               "--set", "simulation.stop=0.01", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "converter 'vsc1' (Vendor.fmu)" in err and says in err and key in err, err
    assert not (tmp_path / "o" / "results.csv").exists()


#: an EMT vendor FMU that is not a DLL (the EMT reference VSC under another file name) with a
#: wrong declaration: (converter keys, what the probe says, the key it names)
DECLARED = {
    "acb ports": ('ports = { u_b = "u_c", u_c = "u_b" }', "it sees the voltage acb",
                  "ports.u_b and ports.u_c"),
    # its monitors are read through the same declared scales, so the current shows it
    "kV against V": ("units = { v_base = 1000.0, i_base = 1000.0 }",
                     "current scaling: 0.001 p.u. for a reference of 1 p.u.: kV against V",
                     "units.i_base"),
    "peak against RMS": ("units = { v_base = 1.4142135623730951, i_base = 1.4142135623730951 }",
                         "peak against RMS (a factor sqrt(2)), too small", "units.i_base"),
}


@pytest.mark.parametrize("case", list(DECLARED))
def test_an_emt_vendor_fmu_declared_wrong_is_refused_by_run(tmp_path, capsys, case):
    keys, says, key = DECLARED[case]
    fmu = tmp_path / "VendorEMT.fmu"
    fmu.write_bytes((ROOT / "fmus" / "EMT_VSC.fmu").read_bytes())
    text = (ROOT / "scenarios" / "case_a_srf.toml").read_text().replace(
        'name = "vsc1"\n', f'name = "vsc1"\nfmu = "{fmu}"\n{keys}\n', 1)
    sc = tmp_path / "case.toml"
    sc.write_text(text)
    rc = main(["run", str(sc), "--quiet", "--set", EMT, "--set", "simulation.stop=0.01",
               "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "converter 'vsc1' (VendorEMT.fmu)" in err and says in err and key in err, err
