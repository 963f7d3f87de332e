"""Every map key's bad value is refused with the map's file:line and what was expected, exit
status 2, and no FMU written."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from realcode_example import MAP  # noqa: E402

from harness.cli import main  # noqa: E402

GOOD = MAP.read_text()

#: (what, replace this line of the good map, with this, the message's words)
CASES = [
    ("unknown shell signal", 'Va = "u_a"', 'Va = "u_x"', "no shell signal 'u_x'"),
    ("unknown DLL input", 'Va = "u_a"', 'Vx = "u_a"', "the DLL has no input named 'Vx'"),
    ("unit it cannot convert", 'Vb = "u_b"', 'Vb = { signal = "u_b", unit = "kV/s" }',
     "unit 'kV/s' is not one GridSync converts"),
    ("a current unit on a voltage", 'Vc = "u_c"', 'Vc = { signal = "u_c", unit = "kA" }',
     "unit 'kA' is a current, and the signal is a voltage"),
    ("RMS of an SI value", 'Ia = "i_conv_a"', 'Ia = { signal = "i_conv_a", scale = "rms" }',
     "the unit 'kA' is not p.u."),
    ("bad scale", 'Ia = "i_conv_a"', 'Ia = { signal = "i_conv_a", unit = "pu", scale = "top" }',
     "expected one of peak, rms"),
    ("unmapped input", 'Ic = "i_conv_c"', '', "the DLL input Ic (kA, Converter current phase c) is not mapped"),
    ("two sources", 'Ib = "i_conv_b"', 'Ib = { signal = "i_conv_b", constant = 0.0 }',
     "give exactly one of signal"),
    ("filter node without a capacitor", 'Ib = "i_conv_b"', 'Ib = { signal = "u_f_b", unit = "kV" }',
     "give [shell] b_f or x_t"),
    ("missing bridge outputs", 'bridge = { a = "Ea", b = "Eb", c = "Ec" }', 'bridge = { a = "Ea", b = "Eb" }',
     "missing bridge outputs"),
    ("no bridge at all", 'bridge = { a = "Ea", b = "Eb", c = "Ec" }', '', "missing bridge outputs"),
    ("unknown bridge output", 'bridge = { a = "Ea", b = "Eb", c = "Ec" }',
     'bridge = { a = "Ea", b = "Eb", c = "Ex" }', "the DLL has no output named 'Ex'"),
    ("unknown monitor signal", 'f_pll = "Fpll"', 'f_pll = "Fpl"', "did you mean 'Fpll'"),
    ("monitor unit of another quantity", 'f_pll = "Fpll"', 'f_pll = { signal = "Fpll", unit = "kV" }',
     "unit 'kV' is a voltage, and the signal is a frequency"),
    ("monitor named like a port", 'a_hat = "Ahat"', 'i_a = "Ahat"', "cannot be a monitor's name"),
    ("unknown DLL parameter", 'KpPLL = 150', 'KpPL = 150', "the DLL has no parameter named 'KpPL'"),
    ("parameter out of range", 'KpPLL = 150', 'KpPLL = -1', "outside the DLL's range"),
    ("integer parameter not whole", 'SyncMethod = 0', 'SyncMethod = 0.5', "expected a whole number"),
    ("parameter not a number", 'KiPLL = 2500', 'KiPLL = "fast"', "expected a number"),
    ("unknown shell key", 'x_f = 0.15', 'xf = 0.15', "unknown key"),
    ("negative filter", 'r_f = 0.005', 'r_f = -0.005', "must be >= 0"),
    ("zero base", 'u_base_kv = 0.69', 'u_base_kv = 0', "must be > 0"),
    ("missing base", 'u_base_kv = 0.69', '', "missing u_base_kv"),
    ("LCL without grid side", 'r_f = 0.005', 'r_f = 0.005\nb_f = 0.05', "needs its grid-side reactance"),
    ("unknown table", '[parameters]', '[parameter]', "unknown table"),
    ("number parameter given a string", 'KpPLL = 150', 'KpPLL = "150"', "expected a number, got the string"),
    ("unknown contract port", 'kp = "KpPLL"', 'kpp = "KpPLL"', "'kpp' is not a converter contract parameter"),
    ("contract port of a parameter not exposed", 'kp = "KpPLL"', 'kp = "KpI"',
     "expected the name of a DLL parameter the map exposes in [parameters]"),
]


@pytest.mark.parametrize("what, old, new, words", CASES, ids=[c[0] for c in CASES])
def test_bad_map_is_refused_with_file_line_and_nothing_written(tmp_path, gfl_dll, capsys,
                                                                what, old, new, words):
    assert old in GOOD
    bad = GOOD.replace(old, new, 1)
    path = tmp_path / "bad.toml"
    path.write_text(bad)
    out = tmp_path / "Vendor.fmu"
    rc = main(["wrap-dll", str(gfl_dll), "--map", str(path), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert words in err, err
    assert "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == [path]
    # file:line of the changed line (or of its table when the key was removed)
    line = next((n for n, text in enumerate(bad.splitlines(), 1) if new and text == new.splitlines()[-1]),
                None)
    if line is not None and words not in ("missing u_base_kv",):
        assert f"{path}:{line}:" in err or f"{path}:{line - 1}:" in err, err
    else:
        assert f"{path}:" in err, err


def test_all_problems_are_listed_at_once(tmp_path, gfl_dll, capsys):
    bad = GOOD.replace('Va = "u_a"', 'Va = "u_x"').replace("KpPLL = 150", "KpPL = 150")
    path = tmp_path / "bad.toml"
    path.write_text(bad)
    assert main(["wrap-dll", str(gfl_dll), "--map", str(path), "-o", str(tmp_path / "v.fmu")]) == 2
    err = capsys.readouterr().err
    # the third: [ports] kp names KpPLL, which the map no longer exposes
    assert "3 problems" in err and "u_x" in err and "KpPL" in err and "ports.kp" in err


def test_not_toml_names_the_file(tmp_path, gfl_dll, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("[shell\n")
    assert main(["wrap-dll", str(gfl_dll), "--map", str(path), "-o", str(tmp_path / "v.fmu")]) == 2
    assert f"{path}: not valid TOML" in capsys.readouterr().err


def test_a_string_parameter_given_a_number_is_refused(tmp_path, capsys):
    path = tmp_path / "map.toml"
    path.write_text('[shell]\ns_base_mva = 1.0\nu_base_kv = 1.0\n[outputs]\n'
                    'bridge = { a = "Ea", b = "Eb", c = "Ec" }\n[parameters]\nSign = 1\n')
    out = tmp_path / "Step.fmu"
    assert main(["wrap-dll", "--source", str(Path(__file__).parent / "dll" / "step_bridge.c"),
                 "--map", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:7: parameters.Sign: Sign is c_string_T: expected a string, got 1" in err, err
    assert not out.exists()


def test_a_dll_that_crashes_in_model_getinfo_is_an_error_not_the_end_of_cosim(tmp_path, capsys):
    """--list reads Model_GetInfo in a child process: the crash is exit 2 with its signal."""
    crash = Path(__file__).parent / "dll" / "crash_getinfo.c"
    assert main(["wrap-dll", "--source", str(crash), "--list"]) == 2
    err = capsys.readouterr().err
    assert "the DLL crashed (SIGSEGV) while it was loaded or in Model_GetInfo" in err, err
    assert "Traceback" not in err
    path = tmp_path / "map.toml"
    path.write_text(GOOD)
    assert main(["wrap-dll", "--source", str(crash), "--map", str(path), "-o",
                 str(tmp_path / "v.fmu")]) == 2
    assert "crashed (SIGSEGV)" in capsys.readouterr().err
    assert not (tmp_path / "v.fmu").exists()


def test_a_file_that_is_not_a_dll(tmp_path, capsys):
    fake = tmp_path / "model.so"
    fake.write_text("not a library")
    assert main(["wrap-dll", str(fake), "--list"]) == 2
    assert "cannot be loaded as a shared object" in capsys.readouterr().err
