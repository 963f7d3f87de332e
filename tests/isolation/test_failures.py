"""A vendor FMU that crashes, exits, hangs or fails in its own process: the run ends with the
documented exit status (3 crash/exit, 4 timeout, 2 fmi2Error), a message naming the instance,
the FMU file, the simulation time and the signal, `summary.json` with "status": "failed", and
every row up to the last completed communication point on disk."""
from __future__ import annotations

import json
import os
import re
import time

import numpy as np
import pandas as pd
import pytest

from harness.cli import main

from vendor_fmu import scenario


def run(capsys, path, out, *extra):
    status = main(["run", str(path), "--out", str(out), "--quiet", *extra])
    return status, capsys.readouterr().err


def summary(out):
    return json.loads((out / "summary.json").read_text())


def reference_rows(tmp_path, acme, capsys):
    """The same scenario in-process without misbehaviour: what every kept row must equal."""
    folder = tmp_path / "ref"
    folder.mkdir()
    status, err = run(capsys, scenario(folder, acme), folder / "out", "--isolation", "none")
    assert status == 0, err
    return pd.read_csv(folder / "out" / "results.csv")


def assert_rows_up_to(out, t_last, reference):
    """The kept rows end at `t_last` and equal the reference run's rows bit for bit."""
    rows = pd.read_csv(out / "results.csv")
    assert rows["time"].iloc[-1] == pytest.approx(t_last, abs=1e-12)
    assert len(rows) == round(t_last / 1e-3) + 1
    np.testing.assert_array_equal(rows.to_numpy(), reference.iloc[:len(rows)].to_numpy())


def test_segfault_in_do_step_ends_the_run_with_status_3(tmp_path, acme, capsys):
    path = scenario(tmp_path, acme, instances={"acme1": {"crash_at": 0.5}})
    status, err = run(capsys, path, tmp_path / "out")
    assert status == 3
    assert "acme1: fmi2DoStep returned fmi2Fatal in the step from t = 0.5 s to 0.501 s" in err
    assert re.search(r"the process running acme\.fmu \(pid \d+\) was killed by signal 11 "
                     r"\(SIGSEGV: Segmentation fault\) during fmi2DoStep", err), err
    assert "the 501 rows up to t = 0.5 s are in" in err
    s = summary(tmp_path / "out")
    assert s["status"] == "failed"
    assert "signal 11 (SIGSEGV" in s["error"] and "acme1" in s["error"]
    assert s["rows"] == 501
    assert_rows_up_to(tmp_path / "out", 0.5, reference_rows(tmp_path, acme, capsys))


def test_segfault_in_instantiate_ends_the_run_with_status_3(tmp_path, acme, capsys, monkeypatch):
    monkeypatch.setenv("ACME_CRASH_ON_INSTANTIATE", "1")
    status, err = run(capsys, scenario(tmp_path, acme), tmp_path / "out")
    assert status == 3
    assert re.search(r"acme1: fmi2Instantiate returned fmi2Error: \[Fatal/isolation\] the process "
                     r"running acme\.fmu \(pid \d+\) was killed by signal 11 \(SIGSEGV", err), err
    assert "no rows were recorded" in err
    assert summary(tmp_path / "out")["status"] == "failed"
    assert not (tmp_path / "out" / "results.csv").exists()


def test_exit_of_the_fmu_process_ends_the_run_with_status_3(tmp_path, acme, capsys):
    path = scenario(tmp_path, acme, instances={"acme1": {"exit_at": 0.2}})
    status, err = run(capsys, path, tmp_path / "out")
    assert status == 3
    assert re.search(r"acme1: fmi2DoStep returned fmi2Fatal in the step from t = 0\.2 s .*"
                     r"the process running acme\.fmu \(pid \d+\) exited with status 7", err), err
    assert summary(tmp_path / "out")["status"] == "failed"
    assert_rows_up_to(tmp_path / "out", 0.2, reference_rows(tmp_path, acme, capsys))


def test_hang_in_do_step_is_killed_after_step_timeout(tmp_path, acme, capsys):
    path = scenario(tmp_path, acme, instances={"acme1": {"hang_at": 0.3}},
                    simulation="step_timeout = 1.0")
    t0 = time.monotonic()
    status, err = run(capsys, path, tmp_path / "out")
    elapsed = time.monotonic() - t0
    assert status == 4
    m = re.search(r"acme1: fmi2DoStep returned fmi2Fatal in the step from t = 0\.3 s to 0\.301 s: "
                  r"\[Fatal/isolation\] fmi2DoStep of acme\.fmu did not return within the "
                  r"step_timeout of 1 s; its process \(pid (\d+)\) was killed \(SIGKILL\)", err)
    assert m, err
    assert not os.path.exists(f"/proc/{m.group(1)}"), "the hung process must be gone"
    assert elapsed < 60                      # 1 s timeout; generous for a loaded machine
    s = summary(tmp_path / "out")
    assert s["status"] == "failed" and "step_timeout of 1 s" in s["error"]
    assert_rows_up_to(tmp_path / "out", 0.3, reference_rows(tmp_path, acme, capsys))


def test_run_timeout_kills_a_hung_isolated_fmu(tmp_path, acme, capsys):
    path = scenario(tmp_path, acme, instances={"acme1": {"hang_at": 0.3}},
                    simulation="run_timeout = 3.0")
    status, err = run(capsys, path, tmp_path / "out")
    assert status == 4
    assert re.search(r"fmi2DoStep of acme\.fmu had not returned when the run_timeout of 3 s ran "
                     r"out; its process \(pid \d+\) was killed", err), err
    assert summary(tmp_path / "out")["status"] == "failed"
    assert_rows_up_to(tmp_path / "out", 0.3, reference_rows(tmp_path, acme, capsys))


def test_run_timeout_stops_an_in_process_run_between_steps(tmp_path, acme, capsys):
    # 2e7 steps of 1 us: far longer than the 1 s allowed on any machine, native loop included
    path = scenario(tmp_path, acme, simulation="run_timeout = 1.0")
    path.write_text(path.read_text().replace("step = 1e-3", "step = 1e-6").replace(
        "stop = 1.0", "stop = 20.0"))
    status, err = run(capsys, path, tmp_path / "out", "--isolation", "none")
    assert status == 4
    m = re.search(r"run_timeout of 1 s exceeded at t = ([0-9.e-]+) s \(simulated [0-9.e-]+ of 20 s\); "
                  r"the run was stopped", err)
    assert m, err
    s = summary(tmp_path / "out")
    assert s["status"] == "failed" and "run_timeout" in s["error"]
    rows = pd.read_csv(tmp_path / "out" / "results.csv")
    assert 0 < rows["time"].iloc[-1] <= float(m.group(1)) < 20.0
    assert len(rows) == s["rows"]


def test_fmi2_error_text_of_an_isolated_fmu_reaches_the_message(tmp_path, acme, capsys):
    path = scenario(tmp_path, acme, instances={"acme1": {"error_at": 0.25}})
    status, err = run(capsys, path, tmp_path / "out")
    assert status == 2
    assert ("acme1: fmi2DoStep returned fmi2Error in the step from t = 0.25 s to 0.251 s: "
            "[Error/logStatusError] acme: DC-link overvoltage trip at t = 0.25 s") in err
    s = summary(tmp_path / "out")
    assert s["status"] == "failed" and "DC-link overvoltage trip" in s["error"]
    assert_rows_up_to(tmp_path / "out", 0.25, reference_rows(tmp_path, acme, capsys))


def test_an_unloadable_binary_is_reported_by_the_host(tmp_path, capsys):
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parents[1] / "scenario"))
    from fakefmu import fake_fmu

    fmu = fake_fmu(tmp_path / "broken.fmu", [("u", "input"), ("y", "output")])
    path = scenario(tmp_path, fmu)
    status, err = run(capsys, path, tmp_path / "out")
    assert status == 2
    assert f"acme1 ({fmu}, GUID " in err        # the instance, the FMU file and its GUID
    assert "): fmi2Instantiate returned fmi2Error: [Error/isolation] broken.fmu: cannot load " \
        "its linux64 binary:" in err
    assert "no rows were recorded" in err
    assert not (tmp_path / "out" / "results.csv").exists()
    assert summary(tmp_path / "out")["status"] == "failed"


def test_ctrl_c_stops_an_isolated_run_cleanly(tmp_path, acme):
    # Ctrl-C signals the whole process group: the host processes ignore it, so the parent
    # stops as it does in-process (exit 130, rows kept) instead of reporting a crashed FMU
    import signal
    import subprocess
    import sys

    path = scenario(tmp_path, acme)
    path.write_text(path.read_text().replace("stop = 1.0", "stop = 1000.0"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "harness.cli", "run", str(path), "--out",
                             str(out), "--quiet"], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / "results.csv").exists() or (out / "results.csv").stat().st_size < 10000:
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGINT)
        err = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "killed by signal" not in err
    assert summary(out)["status"] == "interrupted"
    assert len(pd.read_csv(out / "results.csv")) > 10
