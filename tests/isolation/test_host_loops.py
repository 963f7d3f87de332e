"""An algebraic loop whose FMUs all live in one host process is iterated inside that host
(harness/master/native/hostloop.py, the shim's gsiso_loop_run): the same values, to the bit,
as the executor's own iteration in-process, one message per communication point, and its
failures as in-process (a member's failed call, no convergence, a non-finite value: the same
message and rows; a host that dies mid-iteration: exit 3, the instance named). A loop with an
in-process member keeps the executor's iteration."""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from harness.fmu import isolation
from harness.master.engine import Master

from test_failures import run, summary

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
from isolation_overhead import loop_system  # noqa: E402  (the benchmark's crane-like loop)


class Rows:
    """Every row of the run, and the messages sent to hosts while it stepped."""

    def open(self, names):
        self.rows = []
        self.sent = isolation.messages() if isolation.shim_library.cache_info().currsize else 0

    def write(self, t, row):
        self.rows.append([t, *row])

    def close(self):
        if isolation.shim_library.cache_info().currsize:
            self.sent = isolation.messages() - self.sent


def _run(fmu: Path, isolation_mode: str, steps: int = 300, fmu2: Path | None = None, **params):
    system = loop_system(fmu, steps, isolation_mode, fmu2)
    comps = tuple(replace(c, parameters={**c.parameters, **params.get(c.name, {})})
                  for c in system.components)
    system = replace(system, components=comps, options=replace(system.options, output_interval=None))
    master = Master(system)
    rec = Rows()
    master.run(rec)
    return master, np.array(rec.rows), rec.sent / steps


def test_a_loop_in_one_host_is_iterated_there_bit_identical_one_message_per_point(acme):
    # from t = 0.01 s on, acme2's gain changes: the loop iterates to a new fixed point
    params = {"acme2": {"k_at": 0.01, "k_after": 2.5}}
    local, rows_in, _ = _run(acme, "none", **params)
    hosted, rows_iso, per_point = _run(acme, "process", **params)
    assert any(n.startswith("loops: acme2.z -> acme1.u -> acme1.z -> acme2.u -> acme2.z iterated "
                            "in the process of its isolated FMUs") for n in hosted.notes)
    assert not any(n.startswith("loops:") for n in local.notes)
    assert rows_in.shape == (301, 5)
    np.testing.assert_array_equal(rows_iso, rows_in)
    # the fixed point moved at t = 0.01 s: u1 = 1 / (1 - 0.09 k1 k2)
    assert rows_in[-1, 1:].tolist() != rows_in[50, 1:].tolist()
    # the queued steps and the iteration travel in one message
    assert per_point == 1.0


def test_the_members_of_a_loop_share_a_host_whatever_their_binaries(acme, acme_heavy):
    # acme2 is another binary (the crane demo's controller and crane): by default each binary
    # has its host, but a loop's members are placed in one, which iterates the loop
    local, rows_in, _ = _run(acme, "none", fmu2=acme_heavy)
    hosted, rows_iso, per_point = _run(acme, "process", fmu2=acme_heavy)
    assert any(n.startswith("loops: acme2.z -> acme1.u") for n in hosted.notes)
    np.testing.assert_array_equal(rows_iso, rows_in)
    assert per_point == 1.0
    # the two binaries really differ: acme_heavy integrates with 50 substeps, acme with 10
    _, rows_same, _ = _run(acme, "none")
    assert not np.array_equal(rows_same, rows_in)


@pytest.mark.parametrize("mode, second", [
    ("each", "acme_heavy"),   # two binaries, host_per_instance: a host each
    ("process", "acme_once"),  # canBeInstantiatedOnlyOncePerProcess: never placed with another
], ids=["a-host-each", "once-per-process-member"])
def test_a_loop_over_two_hosts_is_iterated_call_by_call(acme, mode, second, request):
    # the loop spans two hosts: the executor iterates it call by call, with the same values
    fmu2 = request.getfixturevalue(second)
    hosted, rows_iso, per_point = _run(acme, mode, fmu2=fmu2)
    assert not any(n.startswith("loops:") for n in hosted.notes)
    _, rows_in, _ = _run(acme, "none", fmu2=fmu2)
    np.testing.assert_array_equal(rows_iso, rows_in)
    assert per_point > 1.5


def test_a_loop_in_a_host_runs_on_the_callers_thread_with_a_pool(acme):
    # threads = 2 and thread-safe members: the pool runs the steps, the loop's one call stays
    # in order on the caller, after them
    system = loop_system(acme, 200, "process")
    comps = tuple(replace(c, thread_safe=True) for c in system.components)
    system = replace(system, components=comps,
                     options=replace(system.options, output_interval=None, threads=2))
    master = Master(system)
    rec = Rows()
    master.run(rec)
    assert any(n.startswith("loops:") for n in master.notes)
    assert master._native.program.pool is not None
    _, reference, _ = _run(acme, "none", steps=200)
    np.testing.assert_array_equal(np.array(rec.rows), reference)


def test_a_loop_with_an_in_process_member_keeps_the_executors_iteration(acme):
    system = loop_system(acme, 200, "process")
    comps = (system.components[0], replace(system.components[1], isolation="none"))
    system = replace(system, components=comps, options=replace(system.options, output_interval=None,
                                                               isolation="auto"))
    master = Master(system)
    rec = Rows()
    master.run(rec)
    assert not any(n.startswith("loops:") for n in master.notes)
    _, reference, _ = _run(acme, "none", steps=200)
    np.testing.assert_array_equal(np.array(rec.rows), reference)
    assert rec.sent / 200 > 1.5            # one message per read of acme1's output


def loop_scenario(folder: Path, fmu: Path, acme2: dict, simulation: str = "",
                  fmu2: Path | None = None) -> Path:
    """The benchmark's loop as a scenario: u1 = 1 + 0.3 z2, u2 = 0.3 z1, 1 s in steps of 1 ms
    (acme2 of `fmu2` when given)."""
    body = ", ".join(f"{k} = {v!r}" for k, v in acme2.items())
    path = folder / "loop.toml"
    path.write_text(f"""[[components]]
name = "acme1"
fmu = "{fmu}"

[[components]]
name = "acme2"
fmu = "{fmu2 or fmu}"
parameters = {{ {body} }}

[[connections]]
from = "acme2.z"
to = "acme1.u"
gain = 0.3
offset = 1.0

[[connections]]
from = "acme1.z"
to = "acme2.u"
gain = 0.3

[simulation]
stop = 1.0
step = 1e-3
algebraic_loops = "iterate"
initialization = "none"
{simulation}
""")
    return path


def _both(tmp_path, capsys, acme, acme2: dict, simulation: str = ""):
    """(status, error text, results.csv bytes) isolated and in-process."""
    out = []
    for mode in ("process", "none"):
        folder = tmp_path / mode
        folder.mkdir()
        sent = isolation.messages() if isolation.shim_library.cache_info().currsize else 0
        status, err = run(capsys, loop_scenario(folder, acme, acme2, simulation), folder / "out",
                          "--isolation", mode)
        if mode == "process":
            # the loop went to the host: one message per point after about 110 for the
            # instantiation and the first point (iterated call by call), against at least four
            # per point call by call (two iterations of a read of each member)
            points = summary(folder / "out")["rows"]
            assert isolation.messages() - sent < 1.5 * points + 120
        out.append((status, err, (folder / "out" / "results.csv").read_bytes()))
    return out


def _failure(err: str) -> str:
    return err.split("run failed: ")[1].split(";")[0]


@pytest.mark.parametrize("acme2, simulation, expected", [
    ({"get_error_at": 0.25},  "",
     "acme2: fmi2GetReal returned fmi2Error at t = 0.25 s: [Error/logStatusError] acme: output "
     "stage fault at t = 0.25 s"),
    ({"k_at": 0.3, "k_after": 20.0}, "", "algebraic loop acme2.z -> acme1.u -> acme1.z -> acme2.u "
     "-> acme2.z did not converge at t = 0.3 s in 50 iterations"),
    ({"k_at": 0.4, "k_after": float("inf")}, "", "acme2.z"),
], ids=["member-error", "no-convergence", "non-finite"])
def test_a_failure_inside_the_hosts_iteration_is_reported_as_in_process(tmp_path, capsys, acme,
                                                                         acme2, simulation,
                                                                         expected):
    (status, err, rows), (status_in, err_in, rows_in) = _both(tmp_path, capsys, acme, acme2,
                                                              simulation)
    assert status == status_in != 0, (err, err_in)
    assert expected in _failure(err), err
    assert _failure(err) == _failure(err_in)
    assert rows == rows_in


def test_a_host_that_dies_mid_iteration_names_the_instance(tmp_path, capsys, acme):
    status, err = run(capsys, loop_scenario(tmp_path, acme, {"get_crash_at": 0.5}),
                      tmp_path / "out")
    assert status == 3, err
    assert "acme2: fmi2GetReal returned fmi2Fatal" in err
    assert "during fmi2GetReal of acme2" in err
    assert "all 2 instances served by that process are lost with it" in err
    ref = tmp_path / "ref"
    ref.mkdir()
    status, err_in = run(capsys, loop_scenario(ref, acme, {}), ref / "out", "--isolation", "none")
    assert status == 0, err_in
    kept = (tmp_path / "out" / "results.csv").read_bytes().splitlines()
    assert len(kept) == summary(tmp_path / "out")["rows"] + 1 >= 400
    assert kept == (ref / "out" / "results.csv").read_bytes().splitlines()[:len(kept)]


def test_a_shared_host_of_two_binaries_that_dies_names_the_instance_and_its_fmu(tmp_path, capsys,
                                                                               acme, acme_heavy):
    status, err = run(capsys, loop_scenario(tmp_path, acme, {"get_crash_at": 0.5}, fmu2=acme_heavy),
                      tmp_path / "out")
    assert status == 3, err
    assert "the process running acme_heavy.fmu" in err
    assert "during fmi2GetReal of acme2" in err
    assert "all 2 instances served by that process are lost with it" in err
    assert summary(tmp_path / "out")["rows"] >= 400


def test_a_second_binary_that_cannot_be_loaded_in_a_shared_host_is_named(tmp_path, capsys, acme):
    # the loop's members share a host; the second binary is loaded there when its instance is
    # instantiated, and its failure names that FMU, not the host's first
    sys.path.insert(0, str(ROOT / "tests" / "scenario"))
    from fakefmu import fake_fmu

    broken = fake_fmu(tmp_path / "broken.fmu", [("u", "input"), ("y", "output")])  # y(u): a loop
    path = tmp_path / "loop.toml"
    path.write_text(f"""[[components]]
name = "acme1"
fmu = "{acme}"

[[components]]
name = "other"
fmu = "{broken}"

[[connections]]
from = "acme1.z"
to = "other.u"

[[connections]]
from = "other.y"
to = "acme1.u"
gain = 0.3

[simulation]
stop = 0.1
step = 1e-3
algebraic_loops = "iterate"
initialization = "none"
""")
    from harness.master.hosting import loop_host_groups
    from harness.master.system import Component, Connection, Options, System

    system = System((Component("acme1", acme, {}), Component("other", broken, {})),
                    (Connection("acme1.z", "other.u"), Connection("other.y", "acme1.u", gain=0.3)),
                    options=Options(stop=0.1, step=1e-3, algebraic_loops="iterate",
                                    initialization="none"))
    master = Master(system)
    try:
        groups = loop_host_groups(master._units, master.loops, master.options)
    finally:
        master.close()
    assert groups["acme1"] == groups["other"]           # one host for both binaries
    status, err = run(capsys, path, tmp_path / "out")
    assert status == 2, err
    assert f"other ({broken}, GUID " in err
    assert "fmi2Instantiate returned fmi2Error: [Error/isolation] broken.fmu: cannot load its " \
        "linux64 binary:" in err
