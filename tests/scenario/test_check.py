"""`cosim check FMU --role ...` on the committed FMUs and on misfits."""
from pathlib import Path

import pytest

from fakefmu import fake_fmu, vsc_fmu
from harness.cli import main

ROOT = Path(__file__).resolve().parents[2]
FMUS = ROOT / "fmus"
needs_fmus = pytest.mark.skipif(not (FMUS / "VSC.fmu").is_file(), reason="committed FMUs not built yet")


def check(capsys, *argv):
    status = main(["check", *map(str, argv)])
    captured = capsys.readouterr()
    return status, captured.out + captured.err


@needs_fmus
@pytest.mark.parametrize("fmu, role", [("VSC.fmu", "converter"), ("Grid.fmu", "grid"),
                                       ("CollectorNetwork_N1.fmu", "network"),
                                       ("CollectorNetwork_N2.fmu", "network")])
def test_committed_fmus_fit_their_roles(capsys, fmu, role):
    status, out = check(capsys, FMUS / fmu, "--role", role)
    assert status == 0, out
    assert f"fits the {role} role" in out and "smoke run 10 ms" in out and "FAIL" not in out


@needs_fmus
def test_reference_vsc_smoke_run_is_at_rest(capsys):
    # on u = 1 + j0 with delta0 = 0 the reference starts at rest: i = (id_normal, iq_normal) = (1, 0)
    status, out = check(capsys, FMUS / "VSC.fmu", "--role", "converter")
    assert "i_re = 1, i_im = 0, f_pll = 50" in out
    assert "i_re, i_im depend on no input" in out


@needs_fmus
def test_network_with_n2_reports_n(capsys):
    status, out = check(capsys, FMUS / "CollectorNetwork_N2.fmu", "--role", "network")
    assert "N = 2" in out and "u_re[2]: output, Real" in out


@needs_fmus
def test_wrong_role_is_a_misfit(capsys):
    status, out = check(capsys, FMUS / "Grid.fmu", "--role", "converter")
    assert status == 1
    assert "FAIL  u_re: is output, the contract needs input" in out
    assert "does not fit the converter role" in out


def test_vendor_names_mapped(tmp_path, capsys):
    path = vsc_fmu(tmp_path / "v.fmu", rename={"u_re": "Vt_re", "u_im": "Vt_im"},
                   units={"u_re": "V", "u_im": "V"})
    status, out = check(capsys, path, "--role", "converter", "--no-smoke")
    assert status == 1 and "u_re: missing input (did you mean 'Vt_re'?)" in out
    status, out = check(capsys, path, "--role", "converter", "--no-smoke",
                        "--ports", "u_re=Vt_re", "u_im=Vt_im")
    assert status == 0, out
    assert "u_re -> Vt_re: input, Real, in V" in out


def test_network_i0_feedthrough_on_u0_is_a_misfit(tmp_path, capsys):
    # no `dependencies` attribute: i0 may depend on every input, u0 included (FMI 2.0 2.2.8)
    vs = [(f"{p}[1]", "parameter") for p in ("parent", "Rb", "Xb", "Rt", "Xt")]
    vs += [("u0_re", "input"), ("u0_im", "input"), ("i_re[1]", "input"), ("i_im[1]", "input"),
           ("u_re[1]", "output"), ("u_im[1]", "output"), ("i0_re", "output"), ("i0_im", "output")]
    status, out = check(capsys, fake_fmu(tmp_path / "n.fmu", vs), "--role", "network", "--no-smoke")
    assert status == 1 and "i0_re depends directly on u0_re, u0_im" in out


@pytest.mark.parametrize("kwargs, message", [({"cosim": False}, "model-exchange only FMU"),
                                             ({"fmi_version": "1.0"}, "FMI version 1.0"),
                                             ({"binary": False}, "no linux64 binary")])
def test_unusable_fmu_exits_2(tmp_path, capsys, kwargs, message):
    path = fake_fmu(tmp_path / "x.fmu", [("u_re", "input")], **kwargs)
    status, out = check(capsys, path, "--role", "converter")
    assert status == 2 and message in out


def test_missing_file(tmp_path, capsys):
    status, out = check(capsys, tmp_path / "none.fmu", "--role", "grid")
    assert status == 2 and "FMU file not found" in out
