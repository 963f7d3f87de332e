"""`[simulation] threads`: the native executor on a pool of threads against one thread.

Bit-identical is the right test here too: every FMU gets the same calls with the same values in
the same order whatever the thread count (only calls that touch neither the same instance nor
the same memory run side by side), so any difference is a defect. `DISPATCH_S = 0` and
`ADAPTIVE = False` send every level with calls for two threads to the pool, so the small test
systems exercise the pool too.
"""
from __future__ import annotations

import os

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from harness.errors import UserError
from harness.master.engine import Master, MasterError
from harness.master.native import binding
from harness.master.native.binding import fuse, levels
from harness.master.system import Component, Connection, Options, System
from harness.master.threads import available_cores, thread_count
from master.support import ListRecorder
from native.test_native import SYSTEMS, scenario_systems, with_options
from reliability.cfmu import c_fmu

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def eager_pool(monkeypatch):
    """Every level with calls for two threads goes to the pool, however cheap its calls, and
    whether or not that was faster."""
    monkeypatch.setattr(binding, "DISPATCH_S", 0.0)
    monkeypatch.setattr(binding, "ADAPTIVE", False)


def run(system: System, threads: int):
    rec = ListRecorder()
    master = Master(with_options(system, threads=threads, engine="native"))
    master.run(rec)
    assert master.engine == "native"
    return np.array(rec.times), np.array(rec.rows), master


def assert_same_bits(a, b):
    assert a[0].shape == b[0].shape and a[1].shape == b[1].shape
    assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()


def test_levels_follow_instances_and_memory():
    # (instance, reads, writes): the levels worked out by hand
    calls = [
        (1, set(), {100}),        # get of instance 1 writes slot 100            -> 0
        (2, set(), {101}),        # another instance, other memory               -> 0
        (3, {100}, set()),        # reads what the first call wrote              -> 1
        (3, set(), {102}),        # the same instance as the call before         -> 2
        (4, {101}, {200}),        # reads 101 (level 0), writes its own copy     -> 1
        (5, set(), {100}),        # rewrites 100, read at level 1 (call 3)       -> 2
        (6, {102, 200}, set()),   # reads what levels 2 and 1 wrote              -> 3
    ]
    assert levels([(h, frozenset(r), frozenset(w)) for h, r, w in calls]) == [0, 0, 1, 2, 1, 2, 3]


def test_fuse_joins_levels_whose_calls_depend_only_on_their_own_instance():
    # (instance, reads, writes): a step of 1 and 2, their reads, a network (3) that reads both,
    # then sets of 1 and 2 from the network's output and reads of 1 and 2 again
    calls = [
        (1, set(), set()),        # step 1                                  level 0
        (2, set(), set()),        # step 2                                  level 0
        (3, set(), set()),        # step 3 (the network)                    level 0
        (1, set(), {10}),         # get 1 -> slot 10                        level 1
        (2, set(), {11}),         # get 2 -> slot 11                        level 1
        (3, {10, 11}, set()),     # set 3 from 10, 11: another instance's   level 2
        (3, set(), {12}),         # get 3 -> 12                             level 3
        (1, {12}, {20}),          # set 1 from 12 (copy into 20)            level 4
        (2, {12}, {21}),          # set 2 from 12 (copy into 21)            level 4
        (1, set(), {30}),         # a derivative get of 1                   level 5
        (2, set(), {31}),         # of 2                                    level 5
    ]
    accesses = [(h, frozenset(r), frozenset(w)) for h, r, w in calls]
    level = levels(accesses)
    assert level == [0, 0, 0, 1, 1, 2, 3, 4, 4, 5, 5]
    # steps and gets: one group of chains; the network's set reads what 1 and 2 wrote: a new
    # group, which its get joins; the sets of 1 and 2 read the network's output: a new group,
    # which their derivative gets join (they touch only their own instance's)
    assert fuse(accesses, level) == [[[0, 3], [1, 4], [2]], [[5, 6]], [[7, 9], [8, 10]]]
    # a write of what another instance read in the group ends it too
    war = [(1, frozenset({5}), frozenset()), (2, frozenset(), frozenset()),
           (2, frozenset(), frozenset({5}))]
    assert fuse(war, levels(war)) == [[[0], [1]], [[2]]]


def test_fuse_never_chains_an_isolated_instances_queued_call_with_its_reads():
    # steps of two isolated converters (1, 2) and an in-process network (3), then their reads:
    # in-process the reads join the steps' group (one chain per instance); isolated, a read
    # after the instance's queued step starts a new group, so both steps are queued (one
    # message per host) before the first read
    calls = [(1, set(), set()), (2, set(), set()), (3, set(), set()),
             (1, set(), {10}), (2, set(), {11}), (3, set(), {12})]
    accesses = [(h, frozenset(r), frozenset(w)) for h, r, w in calls]
    level = levels(accesses)
    assert fuse(accesses, level) == [[[0, 3], [1, 4], [2, 5]]]
    queued = [1, 1, 0, -1, -1, 0]
    assert fuse(accesses, level, queued) == [[[0], [1], [2]], [[3], [4], [5]]]
    # queued calls after queued calls (a set, then the step) still chain
    sets = [(1, frozenset({5}), frozenset({20})), (1, frozenset(), frozenset())]
    assert fuse(sets, levels(sets), [1, 1]) == [[[0, 1]]]


def test_thread_count_defaults_to_the_available_cores(monkeypatch):
    assert thread_count(None) == available_cores() == len(os.sched_getaffinity(0))
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2})
    assert available_cores() == 3
    assert thread_count(3) == 3
    for bad in (0, 65, 1.5, True, "2"):
        with pytest.raises(UserError, match="simulation.threads"):
            thread_count(bad)


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_master_systems_bit_identical_across_threads(fmu, name, eager_pool):
    system = SYSTEMS[name](fmu)
    one = run(system, 1)
    assert one[2]._native.threads == 1
    for threads in (2, 3):
        assert_same_bits(run(system, threads), one)


def plant(stop: float) -> System:
    from harness.scenario.load import load
    from harness.scenario.powersystem import compile_scenario

    system = compile_scenario(load(ROOT / "scenarios/plants/plant_three_feeders.toml", [])).system
    return with_options(system, stop=stop)


@pytest.mark.parametrize("eager", [False, True], ids=["measured", "every level"])
def test_a_plant_bit_identical_across_threads(eager, monkeypatch):
    """12 converters on three feeders to the fault (at 0.2 s): the converters' steps, sets and
    gets run side by side (every level) or as their measured costs say (measured)."""
    if eager:
        monkeypatch.setattr(binding, "DISPATCH_S", 0.0)
        monkeypatch.setattr(binding, "ADAPTIVE", False)
    system = plant(0.2)
    one = run(system, 1)
    two = run(system, 2)
    assert_same_bits(two, one)
    assert two[2]._native.threads == 2
    if eager:                                                # the pool ran every point
        assert two[2]._native.program.spread_levels() >= 1
        assert two[2]._native.pooled_share() > 0.9
    # measured: 12 converters' calls cost a few microseconds a point, which two threads would
    # save less of than binding.DISPATCH_S: whether a level goes to the pool is the costs' word
    assert not [n for n in two[2].notes if n.startswith("threads:")]   # all GridSync FMUs


def test_a_plant_point_runs_as_few_chained_levels(eager_pool):
    """The point's steps and both passes are one list: each converter's step and output read
    are one chain, its input set and derivative read another, so the point list has three
    pooled levels (the network's calls between them on the caller), not five (two of them then
    join across points: the next test)."""
    two = run(plant(0.12), 2)[2]
    program = two._native.program
    point = program._lists["point"]
    assert point >= 0
    arrays = program.plist_arrays[point]
    assert int(arrays["spread"].sum()) == 3
    heads = arrays["chain"][arrays["chain"] > 0]
    assert heads.sum() == len(arrays["order"])           # every call in exactly one chain
    assert (heads == 2).sum() >= 2 * 12                   # step+get and set+derivative get
    stats = two._native.pool_stats()
    assert stats["calibrated"] >= 8
    assert binding.SPIN_S <= stats["spin_s"] <= 200e-6


def test_a_pooled_point_joins_its_last_level_to_the_next_points_first(eager_pool):
    """The converters' derivative sets (the point's last level) and the next point's steps and
    output reads (its first) run as one level: each converter's chain is set, step, get, and
    the pool synchronizes twice a point (the row due every other point at this plant's
    recording interval closes the last level on its own first)."""
    two = run(plant(0.12), 2)[2]
    program = two._native.program
    wrap = program.plist_arrays[program._lists["wrap"]]
    assert len(wrap["level0"]) == 2 and int(wrap["spread"][0]) == 1
    heads = wrap["chain"][wrap["chain"] > 0]
    assert (heads == 3).sum() == 12                      # the converters: set, step, get
    assert heads.sum() == len(wrap["order"])
    stats = two._native.pool_stats()
    step, interval = two.system.options.step, two.system.options.output_interval
    due = round(interval / step)                         # points per row: 2
    assert stats["wrapped"] >= (stats["pooled"] - 8) * (due - 1) / due - 16




def test_the_partition_gives_each_thread_a_contiguous_run_of_the_small_chains(eager_pool):
    """The converters' chains of a pooled level go to the threads in contiguous runs (their
    slots in the shared buffers are neighbours: dealt in turn, two cores would write the same
    cache lines), the large ones (more than a quarter of a share) first; every chain is dealt
    once, and the chains per claim are at least 1."""
    two = run(plant(0.12), 2)[2]
    program = two._native.program
    arrays = program.plist_arrays[program._lists["point"]]
    per = arrays["cost"]
    threads = 2
    for level in np.flatnonzero(arrays["spread"]):
        a, b = arrays["level0"][level], arrays["level0"][level + 1]
        heads = [q for q in range(a, b) if arrays["chain"][q]]
        off = arrays["part0"][level * (threads + 3):(level + 1) * (threads + 3)]
        assert off[0] == a and off[threads + 2] >= 1
        dealt = list(arrays["part"][off[0]:off[threads + 1]])
        assert sorted(dealt) == heads                         # each chain once
        costs = np.where(np.isfinite(per[heads]), per[heads], 0.0)
        large = 0.25 * costs.sum() / threads
        runs = []
        for t in range(threads):
            share = list(arrays["part"][off[1 + t]:off[2 + t]])
            small = [q for q in share if not per[q] > large]
            assert small == sorted(small)                     # in list order
            runs.append(small)
        small_all = [q for q in heads if not per[q] > large]
        assert sum(runs, []) == small_all                     # thread 0's run, then thread 1's
@pytest.mark.parametrize("eager", [False, True], ids=["measured", "every level"])
def test_an_emt_plant_bit_identical_across_threads(eager, monkeypatch):
    """The plant of three feeders in the EMT domain, 2000 steps of 5 us."""
    from harness.scenario.load import load
    from harness.scenario.powersystem import compile_scenario

    if eager:
        monkeypatch.setattr(binding, "DISPATCH_S", 0.0)
        monkeypatch.setattr(binding, "ADAPTIVE", False)
    system = compile_scenario(load(ROOT / "scenarios/plants/plant_three_feeders.toml",
                                   ['simulation.domain="emt"', "simulation.step=5e-6"])).system
    system = with_options(system, stop=0.01)
    one = run(system, 1)
    two = run(system, 2)
    assert_same_bits(two, one)
    assert two[2]._native.threads == 2


@pytest.mark.slow
def test_every_committed_scenario_bit_identical_across_threads(eager_pool):
    names = []
    for name, system in scenario_systems():
        assert_same_bits(run(system, 2), run(system, 1))
        names.append(name)
    assert len(names) >= 10


# ------------------------------------------------------------------ FMUs not safe to share
#: a vendor-style FMU whose fmi2DoStep notices another call of the same binary inside it at the
#: same time (a global counter, as a non-reentrant FMU's globals would be corrupted) and a call
#: from another thread than the one that initialized the instance; a clash makes its output NaN,
#: which stops the run (FAIL_ON_CLASH; the "counting" build only counts). Each step busy-waits
#: about 20 us so that two threads do overlap.
GUARD_VARIABLES = [("u", "input", 0.0), ("y", "output", 1.0), ("clashes", "output", 0.0),
                   ("foreign", "output", 0.0), ("home", "local", 0.0)]
GUARD_BODY = r"""
static int inside;                       /* calls of this binary inside fmi2DoStep right now */
static __thread char here;               /* its address tells the thread */
static void on_exit_init(M *m) { V(home) = (double)(size_t)&here; V(y) = V(u) + 1.0; }
static void on_step(M *m, double t, double h) {
    int others = __atomic_fetch_add(&inside, 1, __ATOMIC_SEQ_CST);
    volatile double spin = 0.0;
    for (int k = 0; k < 20000; k++) spin += 1e-9 * k;
    if (others != 0 || __atomic_load_n(&inside, __ATOMIC_SEQ_CST) != 1) V(clashes) += 1.0;
    if ((double)(size_t)&here != V(home)) V(foreign) += 1.0;
    __atomic_fetch_sub(&inside, 1, __ATOMIC_SEQ_CST);
    V(y) = V(clashes) > 0.0 && FAIL_ON_CLASH ? NAN : V(u) + 1.0;
}
"""


@pytest.fixture(scope="module")
def guard_fmus(tmp_path_factory):
    """The guard FMU, and a second binary of it that counts clashes without failing."""
    folder = tmp_path_factory.mktemp("guard")
    return [c_fmu(folder / f"{name}.fmu", GUARD_VARIABLES,
                  f"#define FAIL_ON_CLASH {fail}\n" + GUARD_BODY, identifier=name)
            for name, fail in (("guard", 1), ("counting", 0))]


def guard_system(fmus: dict[Path, bool | None], count: int = 4) -> System:
    """`count` instances of each FMU (told thread_safe as given), in one chain."""
    comps = [Component(f"g{k}_{i}", path, isolation="none", thread_safe=safe)
             for k, (path, safe) in enumerate(fmus.items()) for i in range(count)]
    names = [c.name for c in comps]
    return System(tuple(comps),
                  tuple(Connection(f"{a}.y", f"{b}.u") for a, b in zip(names, names[1:])),
                  options=Options(stop=0.1, step=1e-3, initialization="none",
                                  input_extrapolation="hold", threads=2))


def columns(master: Master, rows: np.ndarray, prefix: str, name: str) -> np.ndarray:
    cols = [i for i, n in enumerate(master.names)
            if n.startswith(prefix) and n.endswith("." + name)]
    assert len(cols) == 4
    return rows[:, cols]


def test_a_vendor_fmu_is_never_called_from_two_threads(guard_fmus, eager_pool):
    """Four instances of an FMU not known to be thread-safe beside four of one told to be: the
    pool runs (the second binary's steps go to both threads, and two of them may overlap: it
    counts that), the first's stay on the master's thread, never two at once."""
    pinned, free = guard_fmus
    rec = ListRecorder()
    master = Master(guard_system({pinned: None, free: True}))
    master.run(rec)
    rows = np.array(rec.rows)
    assert not columns(master, rows, "g0_", "clashes").any()
    assert not columns(master, rows, "g0_", "foreign").any()
    assert (columns(master, rows, "g1_", "foreign")[-1].sum()
            + columns(master, rows, "g1_", "clashes")[-1].sum()) > 0
    assert any("g0_0 (not known to be thread-safe" in n for n in master.notes)


def test_the_guard_fmu_does_see_a_second_thread(guard_fmus, eager_pool):
    """The control: told thread_safe, its steps run on two threads, and it notices (calls from a
    thread that did not initialize it; two threads inside one binary stop the run)."""
    rec = ListRecorder()
    master = Master(guard_system({guard_fmus[0]: True}))
    try:
        master.run(rec)
    except MasterError as exc:            # two steps did overlap: the NaN stopped the run
        assert "clashes" in str(exc) or ".y" in str(exc), exc
        return
    rows = np.array(rec.rows)
    assert columns(master, rows, "g0_", "foreign")[-1].sum() > 0


def test_once_per_process_and_thread_safe_false_stay_on_one_thread(guard_fmus):
    from harness.master.ports import Unit
    from harness.master.threads import concurrent_calls
    from harness.fmu import FmuStore

    store = FmuStore()
    try:
        told = Unit(Component("a", guard_fmus[0], isolation="none", thread_safe=False), store)
        assert concurrent_calls(told) == (False, "thread_safe = false")
        once = Unit(Component("b", guard_fmus[0], isolation="none", thread_safe=True), store)
        once.archive.only_once_per_process = True
        assert concurrent_calls(once) == (False, "canBeInstantiatedOnlyOncePerProcess")
        isolated = Unit(Component("c", guard_fmus[1], isolation="process"), store)
        assert not concurrent_calls(isolated)[0]
        isolated = Unit(Component("d", guard_fmus[1], isolation="process", thread_safe=True),
                        store)
        assert concurrent_calls(isolated)[0]
    finally:
        store.close()


def test_the_threads_key_of_a_scenario(tmp_path):
    from harness.scenario.load import load
    from harness.scenario.powersystem import compile_scenario

    text = (ROOT / "scenarios/case_b_ffc.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(text.replace("[simulation]", "[simulation]\nthreads = 3", 1))
    assert compile_scenario(load(path, [])).system.options.threads == 3
    path.write_text(text.replace("[simulation]", "[simulation]\nthreads = 0", 1))
    with pytest.raises(UserError, match="threads"):
        load(path, [])


def test_a_failure_reads_the_same_on_any_number_of_threads(fmu, eager_pool, tmp_path):
    """Three FMUs fail in the same step (at 0.5 s, after the pool's first calibration of 8
    points: their steps run side by side): the error names the one a single thread meets
    first, and the rows before the step are kept, whatever the threads."""
    from harness.fmu import FmuCallError
    from harness.results.writer import CsvRecorder

    comps = tuple(Component(name, fmu("Fails")) for name in ("bad1", "bad2", "bad3"))
    comps += (Component("src", fmu("Gain"), {"a": 0.0, "w": 1.5}),)
    system = System(comps, tuple(Connection("src.y", f"{b.name}.u") for b in comps[:3]),
                    options=Options(stop=1.0, step=0.01, initialization="none",
                                    outputs=("bad1.y",)))
    texts, files = [], []
    for threads in (1, 2, 3):
        folder = tmp_path / f"t{threads}"
        with pytest.raises(FmuCallError) as err:
            Master(with_options(system, threads=threads)).run(CsvRecorder(folder, parquet=False))
        texts.append(str(err.value))
        files.append((folder / "results.csv").read_text())
    assert texts[0].startswith("bad1: fmi2DoStep returned fmi2Error in the step from t = 0.49 s")
    assert texts[1] == texts[0] and texts[2] == texts[0]
    assert files[1] == files[0] and files[2] == files[0]
    assert len(files[0].splitlines()) == 51              # the header and t = 0 to 0.49 s


def test_a_failing_step_in_a_wrapped_level_reads_the_same(fmu, eager_pool, tmp_path):
    """As above with a row every 0.05 s: the failing step (0.49 s to 0.5 s) runs in the level
    that joins the point 0.49 s's last calls to the next point's steps, and the error and the
    rows are still those of one thread."""
    from harness.fmu import FmuCallError
    from harness.results.writer import CsvRecorder

    comps = tuple(Component(name, fmu("Fails")) for name in ("bad1", "bad2", "bad3"))
    comps += (Component("src", fmu("Gain"), {"a": 0.0, "w": 1.5}),)
    system = System(comps, tuple(Connection("src.y", f"{b.name}.u") for b in comps[:3]),
                    options=Options(stop=1.0, step=0.01, initialization="none",
                                    outputs=("bad1.y",), output_interval=0.05))
    texts, files, wrapped = [], [], []
    for threads in (1, 2, 3):
        folder = tmp_path / f"t{threads}"
        master = Master(with_options(system, threads=threads))
        with pytest.raises(FmuCallError) as err:
            master.run(CsvRecorder(folder, parquet=False))
        texts.append(str(err.value))
        files.append((folder / "results.csv").read_text())
        wrapped.append(master._native.pool_stats())
    assert texts[0].startswith("bad1: fmi2DoStep returned fmi2Error in the step from t = 0.49 s")
    assert texts[1] == texts[0] and texts[2] == texts[0]
    assert files[1] == files[0] and files[2] == files[0]
    assert len(files[0].splitlines()) == 11              # the header and t = 0 to 0.45 s
    assert wrapped[0] is None and wrapped[1]["wrapped"] > 0 and wrapped[2]["wrapped"] > 0
