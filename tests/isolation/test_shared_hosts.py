"""Isolated instances of one FMU binary share a host process, their calls pipelined (sets and
fmi2DoStep queued, one message per host and communication point): results bit-identical to
in-process on the vendor plant and on every committed scenario run isolated; a queued step's
failure and a shared host's crash end the run as with a host per instance (the instance named,
the exit status, the rows up to the last completed point kept)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from harness.cli import main
from harness.fmu import FmuArchive, Instance
from harness.fmu import isolation

from test_failures import assert_rows_up_to, run, summary
from vendor_fmu import scenario
from vendor_plant import plant_scenario

ROOT = Path(__file__).resolve().parents[2]
FOUR = {f"acme{i}": {} for i in range(1, 5)}


def test_instances_of_one_binary_share_a_host_unless_told_or_once(acme, acme_once):
    shared = [Instance(FmuArchive(acme), f"a{i}", isolated=True) for i in range(3)]
    own = Instance(FmuArchive(acme), "own", isolated=True, own_host=True)
    once = [Instance(FmuArchive(acme_once), f"o{i}", isolated=True) for i in range(2)]
    try:
        assert len({isolation.pid(i.handle) for i in shared}) == 1
        assert isolation.host_instances(shared[0].handle) == 3
        assert isolation.pid(own.handle) != isolation.pid(shared[0].handle)
        assert isolation.host_instances(own.handle) == 1
        assert len({isolation.pid(i.handle) for i in once}) == 2
    finally:
        for inst in shared + [own] + once:
            inst.close()


def test_the_vendor_plant_isolated_is_bit_identical_to_in_process(tmp_path, capsys):
    path = plant_scenario(tmp_path, 10, 0.06)      # into the fault (0.04 s)
    outs = {}
    for label, extra in (("inproc", ["--isolation", "none"]), ("shared", ["--isolation", "process"]),
                         ("own", ["--isolation", "process",
                                  "--set", "simulation.host_per_instance=true"])):
        status, err = run(capsys, path, tmp_path / label, *extra)
        assert status == 0, err
        outs[label] = (tmp_path / label / "results.csv").read_bytes()
    assert outs["shared"] == outs["inproc"]
    assert outs["own"] == outs["inproc"]



def messages_per_point(capsys, folder: Path, threads: str) -> tuple[float, bytes, list[str]]:
    """Messages to the hosts per communication point of the vendor plant of 10 isolated
    converters (the default isolation) on `threads` ("" unset): the difference between runs of
    200 and 400 points, so initialization does not count; the longer run's results and notes."""
    sent = []
    for stop in (0.01, 0.02):
        sim = f"threads = {threads}" if threads else ""
        (folder / f"{stop}").mkdir(parents=True)
        path = plant_scenario(folder / f"{stop}", 10, stop, sim)
        before = isolation.messages()
        status, err = run(capsys, path, folder / f"{stop}" / "out")
        assert status == 0, err
        sent.append(isolation.messages() - before)
    out = folder / "0.02" / "out"
    notes = json.loads((out / "summary.json").read_text())["notes"]
    return (sent[1] - sent[0]) / 200, (out / "results.csv").read_bytes(), notes


@pytest.mark.parametrize("threads", ["", "1", "2"])
def test_isolated_converters_keep_one_message_per_host_and_step(tmp_path, capsys, threads):
    """On any thread count (unset: the available cores) the pool's order keeps one message per
    host and point: an isolated instance's queued step is never chained with its reads
    (binding.fuse), so every instance of a host has queued its step before the first read.
    Chained, it was 10 per point (a plant of 50: 45x in-process against 2.7x)."""
    per_point, results, notes = messages_per_point(capsys, tmp_path / "iso", threads)
    assert per_point == 1.0
    if threads != "1":          # the pool ran (the isolated converters on the master's thread)
        assert any(n.startswith("threads: called on the master's thread only: F1_1") for n in notes)
    (tmp_path / "ref").mkdir()
    ref = plant_scenario(tmp_path / "ref", 10, 0.02, "threads = 1")
    status, err = run(capsys, ref, tmp_path / "ref" / "out", "--isolation", "none")
    assert status == 0, err
    assert results == (tmp_path / "ref" / "out" / "results.csv").read_bytes()


#: the committed scenarios that run one case and record results.csv (plant_200 is
#: benchmarks/isolation_overhead.py's size; case_a_dll needs `cosim wrap-dll` first)
COMMITTED = ["case_a_ffc.toml", "case_a_srf.toml", "case_a_methods.toml", "case_b_ffc.toml",
             "case_b_srf.toml", "plants/plant_three_feeders.toml", "emt/case_a_ag.toml"]


@pytest.mark.slow
@pytest.mark.parametrize("name", COMMITTED)
def test_a_committed_scenario_run_isolated_is_bit_identical(tmp_path, name):
    case = ROOT / "scenarios" / name
    common = ["--quiet", "--set", "simulation.stop=0.3"]      # through the fault's start
    assert main(["run", str(case), "--out", str(tmp_path / "inproc"), *common,
                 "--isolation", "none"]) == 0
    assert main(["run", str(case), "--out", str(tmp_path / "iso"), *common,
                 "--isolation", "process"]) == 0
    files = sorted(p.relative_to(tmp_path / "inproc")
                   for p in (tmp_path / "inproc").rglob("results.csv"))   # a sweep: one per run
    assert files
    for rel in files:
        assert (tmp_path / "iso" / rel).read_bytes() == (tmp_path / "inproc" / rel).read_bytes()


def test_a_shared_host_crash_names_the_instance_and_keeps_the_rows(tmp_path, acme, capsys):
    path = scenario(tmp_path, acme, instances=dict(FOUR, acme3={"crash_at": 0.5}))
    status, err = run(capsys, path, tmp_path / "out")
    assert status == 3, err
    assert "acme3: fmi2DoStep returned fmi2Fatal in the step from t = 0.5 s to 0.501 s" in err
    assert "during fmi2DoStep of acme3" in err
    assert "all 4 instances served by that process are lost with it" in err
    assert summary(tmp_path / "out")["rows"] == 501
    ref = tmp_path / "ref"
    ref.mkdir()
    status, err = run(capsys, scenario(ref, acme, instances=FOUR), ref / "out", "--isolation", "none")
    assert status == 0, err
    import pandas as pd
    assert_rows_up_to(tmp_path / "out", 0.5, pd.read_csv(ref / "out" / "results.csv"))


def test_a_queued_step_that_fails_is_reported_as_that_instances_step(tmp_path, acme, capsys):
    path = scenario(tmp_path, acme, instances=dict(FOUR, acme2={"error_at": 0.25}))
    status, err = run(capsys, path, tmp_path / "out")
    assert status == 2, err
    assert ("acme2: fmi2DoStep returned fmi2Error in the step from t = 0.25 s to 0.251 s: "
            "[Error/logStatusError] acme: DC-link overvoltage trip at t = 0.25 s") in err
    # what the in-process run of the same scenario says and keeps
    ref = tmp_path / "ref"
    ref.mkdir()
    status_in, err_in = run(capsys, scenario(ref, acme, instances=dict(FOUR, acme2={"error_at": 0.25})),
                            ref / "out", "--isolation", "none")
    assert status_in == status
    assert err_in.split("run failed: ")[1].split(";")[0] == err.split("run failed: ")[1].split(";")[0]
    assert (tmp_path / "out" / "results.csv").read_bytes() == (ref / "out" / "results.csv").read_bytes()
