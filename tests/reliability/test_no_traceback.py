"""No traceback reaches a user for an expected condition: a closed pipe, Ctrl-C, paths that
cannot be read or written, damaged FMUs, a GUID that does not match the binary."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cfmu import CONVERTER_BODY, CONVERTER_VARIABLES, c_fmu
from harness.analysis.verdicts import classify
from harness.cli import main

ROOT = Path(__file__).resolve().parents[2]
CASE_A = ROOT / "scenarios" / "case_a_ffc.toml"
needs_fmus = pytest.mark.skipif(not (ROOT / "fmus" / "VSC.fmu").is_file(),
                                reason="committed FMUs not built")


def cosim_process(*argv, **kwargs):
    """`cosim ...` in a child process (the installed entry point's code path)."""
    return subprocess.Popen([sys.executable, "-c", "import sys; from harness.cli import main; "
                             "sys.exit(main())", *map(str, argv)], **kwargs)


def cosim(capsys, *argv):
    status = main([str(a) for a in argv])
    return status, capsys.readouterr().err


def with_vsc(tmp_path, fmu: Path) -> Path:
    """Case A with the converter's FMU replaced."""
    text = CASE_A.read_text().replace('rating_mw = 2.0\n',
                                      f'rating_mw = 2.0\nfmu = "{fmu.as_posix()}"\n', 1)
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


@needs_fmus
def test_closed_pipe_is_quiet():
    """`cosim info fmus/VSC.fmu | head`: the reader is gone before the report is written."""
    proc = cosim_process("info", ROOT / "fmus" / "VSC.fmu", stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    proc.stdout.close()                       # closed before the child has imported anything
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141      # 128 + SIGPIPE, what a shell shows for `yes | head`
    assert err == ""


@needs_fmus
def test_ctrl_c_stops_cleanly_and_keeps_the_rows(tmp_path):
    out = tmp_path / "out"
    proc = cosim_process("run", CASE_A, "--out", out, "--set", "simulation.stop=1000",
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    csv = out / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:        # wait until it is running and writing rows
        if csv.is_file() and csv.stat().st_size > 20_000:
            break
        time.sleep(0.05)
    else:
        proc.kill()
        pytest.fail("the run wrote no rows within 120 s")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    err = err.decode()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "cosim run: interrupted" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    df = pd.read_csv(csv)                     # every row whole, as many as the summary says
    assert len(df) == summary["rows"] > 100
    assert np.all(np.diff(df["time"]) > 0) and np.all(np.isfinite(df.to_numpy()))
    assert f"interrupted; {summary['rows']} rows kept in {csv}" in err


def test_unreadable_scenario(tmp_path, capsys):
    status, err = cosim(capsys, "run", tmp_path, "--out", tmp_path / "o")   # a folder
    assert status == 2 and "Traceback" not in err
    assert f"{tmp_path}: cannot read" in err
    assert not (tmp_path / "o").exists()


@needs_fmus
@pytest.mark.parametrize("kind", ["file", "under-a-file"])
def test_unwritable_result_folder(tmp_path, capsys, kind):
    blocker = tmp_path / "taken"
    blocker.write_text("not a folder")
    out = blocker if kind == "file" else blocker / "sub"
    status, err = cosim(capsys, "run", CASE_A, "--out", out, "--quiet")
    assert status == 2 and "Traceback" not in err
    assert f"{CASE_A}: cannot write the results into {out}" in err
    assert blocker.read_text() == "not a folder"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads and writes files whatever their mode")
def test_permission_denied(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text(CASE_A.read_text())
    scenario.chmod(0)
    status, err = cosim(capsys, "run", scenario, "--out", tmp_path / "o")
    assert status == 2 and "Permission denied" in err and f"{scenario}" in err


@needs_fmus
def test_damaged_member_of_an_fmu(tmp_path, capsys):
    """A copy with a corrupted binary: the zip directory reads, the CRC check does not."""
    src = ROOT / "fmus" / "VSC.fmu"
    bad = tmp_path / "VSC.fmu"
    data = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as zf:
        info = zf.getinfo("binaries/linux64/GridSync_VSC.so")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    for k in range(start + 100, start + 200):
        data[k] ^= 0xFF
    bad.write_bytes(bytes(data))
    scenario = with_vsc(tmp_path, bad)
    status, err = cosim(capsys, "run", scenario, "--out", tmp_path / "o")
    assert status == 2 and "Traceback" not in err
    assert f"{scenario}:" in err and f"vsc1: {bad}: corrupt FMU archive" in err
    assert "binaries/linux64/GridSync_VSC.so does not unpack" in err
    assert not (tmp_path / "o").exists()


@needs_fmus
def test_guid_mismatch_names_instance_file_and_guid(tmp_path, capsys):
    fmu = c_fmu(tmp_path / "Vendor.fmu", CONVERTER_VARIABLES, CONVERTER_BODY,
                identifier="vendor_pll", md_guid="{not-the-binary-s-guid}")
    scenario = tmp_path / "g.toml"
    scenario.write_text(with_vsc(tmp_path, fmu).read_text().replace(
        '[simulation]\n', '[simulation]\ninitialization = "none"\n')
        .replace('sync_method = "ffc"\n', ''))
    out = tmp_path / "o"
    status, err = cosim(capsys, "run", scenario, "--out", out, "--quiet")
    assert status == 2 and "Traceback" not in err
    assert (f"{scenario}: run failed: vsc1 ({fmu}, GUID {{not-the-binary-s-guid}}): "
            "fmi2Instantiate returned fmi2Error") in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "fmi2Instantiate" in summary["error"]
    assert not (out / "results.csv").exists()


@needs_fmus
def test_guid_mismatch_of_an_exported_fmu_says_what_the_binary_expects(tmp_path, capsys):
    src = ROOT / "fmus" / "VSC.fmu"
    bad = tmp_path / "VSC.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                guid = text.split('guid="', 1)[1].split('"', 1)[0]
                data = text.replace(guid, "{00000000-1111-2222-3333-444444444444}").encode()
            zout.writestr(item, data)
    status, err = cosim(capsys, "run", with_vsc(tmp_path, bad), "--out", tmp_path / "o")
    assert status == 2 and "Traceback" not in err
    assert f"vsc1 ({bad}, GUID {{00000000-1111-2222-3333-444444444444}})" in err
    assert f"does not match this binary ({guid})" in err


def test_a_short_window_is_not_judged_over_the_last_0_s():
    t = 0.7 + np.arange(3) * 1e-4                   # a post-fault window of three rows
    w = classify(t, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    assert "over the last 0 s" not in w["reason"]
    assert "over the last 0.0001 s (the window is only 0.0002 s long" in w["reason"]
    # a full window keeps the plain text
    t = np.arange(1000) * 1e-3
    w = classify(t, np.zeros(1000), np.zeros(1000), np.zeros(1000), np.zeros(1000))
    assert "over the last 0.1 s;" in w["reason"]


@needs_fmus
def test_a_run_ending_just_after_clearance(tmp_path, capsys):
    out = tmp_path / "o"
    status, err = cosim(capsys, "run", CASE_A, "--out", out, "--quiet",
                        "--set", "simulation.stop=0.7003")
    assert status == 0, err
    post = json.loads((out / "summary.json").read_text())["verdicts"]["vsc1"]["post_fault"]
    assert "last 0 s" not in post["reason"] and "the window is only" in post["reason"]


@needs_fmus
@pytest.mark.parametrize("command", ["export", "report"])
def test_other_commands_with_an_unwritable_output(tmp_path, capsys, command):
    """The CLI's last resort for a path that cannot be written: the path and the reason."""
    blocker = tmp_path / "taken"
    blocker.write_text("not a folder")
    out = blocker / "sub" / "x"
    if command == "export":
        argv = ["export", ROOT / "tests" / "master" / "models" / "Gain.mo", "--model", "Gain",
                "-o", out]
    else:
        assert main(["run", str(CASE_A), "--out", str(tmp_path / "res"), "--quiet",
                     "--set", "simulation.stop=0.01"]) == 0
        argv = ["report", tmp_path / "res", "-o", out]
    status, err = cosim(capsys, *argv)
    assert status == 2 and "Traceback" not in err
    assert err.startswith(f"cosim {command}: error: ") and str(blocker) in err
    assert blocker.read_text() == "not a folder"


def test_a_full_disk_mid_run_stops_with_the_file_named(tmp_path, capsys, monkeypatch):
    """The writer thread's error (here ENOSPC at the third chunk) ends the run with exit 2, the
    file and the reason named, no traceback; the chunks before it stay in results.csv and the
    summary says the run failed."""
    from harness.results import writer

    real_write = writer.CsvSink.write
    written = []

    def filling(self, times, rows):
        if len(written) == 2:
            raise OSError(28, "No space left on device")
        real_write(self, times, rows)
        written.append(len(times))

    monkeypatch.setattr(writer.CsvSink, "write", filling)
    out = tmp_path / "run"
    assert main(["run", str(CASE_A), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert f"{out / 'results.csv'}: could not be written: No space left on device" in err
    assert f"; the {sum(written)} rows up to t = " in err         # what is on disk, not more
    rows = pd.read_csv(out / "results.csv")
    assert len(rows) == sum(written) and len(rows) > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "No space left on device" in summary["error"]
    assert summary["rows"] == len(rows)
    assert summary["final_values"]["vsc1.f_pll"] == rows["vsc1.f_pll"].iloc[-1]
