"""Bisection statuses on synthetic criteria whose boundary is known exactly."""
from __future__ import annotations

import math

import pytest

from harness.campaign import search
from harness.campaign.search import (FAILED, FAILED_RUN, FOUND, NOT_MONOTONIC, STABLE,
                                     STABLE_AT_BOTH_BOUNDS, UNSTABLE, UNSTABLE_AT_BOTH_BOUNDS,
                                     Bisection, SearchGroup, judge, step_count)


def drive(b: Bisection, outcome) -> list[list[float]]:
    """Run the search to its end with `outcome(value) -> (outcome, reason)`; the batches."""
    batches = []
    while not b.done:
        batch = b.pending()
        assert batch, "a search that is not done must ask for something"
        batches.append(batch)
        for v in batch:
            b.record(v, *outcome(v))
    return batches


def threshold(x0: float, stable_above: bool = True):
    return lambda v: ((STABLE if (v > x0) == stable_above else UNSTABLE), "")


@pytest.mark.parametrize("x0,stable_above", [(0.1337, True), (0.2861, False), (0.06, True)])
def test_monotonic_criterion_is_found_within_the_tolerance(x0, stable_above):
    b = Bisection(0.05, 0.30, 0.005)
    batches = drive(b, threshold(x0, stable_above))
    assert b.status == FOUND
    assert b.critical_low <= x0 <= b.critical_high
    assert b.critical_high - b.critical_low <= 0.005 + 1e-12
    assert abs(b.critical - x0) <= 0.0025 + 1e-12
    assert b.stable_side == ("high" if stable_above else "low")
    # first batch: both bounds and the 3 scan points at once; then one value per step
    assert len(batches[0]) == 5 and all(len(x) == 1 for x in batches[1:])
    # 0.25 / 4 = 0.0625 -> 0.0039 after 4 halvings
    assert b.runs == 5 + 4 == step_count(0.05, 0.30, 0.005)


def test_stable_and_unstable_at_both_bounds():
    b = Bisection(0.05, 0.30, 0.005)
    drive(b, lambda v: (STABLE, ""))
    assert b.status == STABLE_AT_BOTH_BOUNDS and b.critical is None and b.runs == 5
    b = Bisection(0.05, 0.30, 0.005)
    drive(b, lambda v: (UNSTABLE, ""))
    assert b.status == UNSTABLE_AT_BOTH_BOUNDS and b.critical is None


def test_a_pocket_between_agreeing_bounds_is_not_monotonic():
    # unstable only in (0.10, 0.15): the bounds agree, the scan point 0.1125 does not
    b = Bisection(0.05, 0.30, 0.005)
    drive(b, lambda v: (UNSTABLE if 0.10 < v < 0.15 else STABLE, ""))
    assert b.status == NOT_MONOTONIC and b.critical is None
    assert "changes 2 times" in b.reason


def test_two_boundaries_are_not_monotonic():
    # stable, then unstable, then stable again above 0.25
    b = Bisection(0.0, 1.0, 0.01)
    drive(b, lambda v: (STABLE if v < 0.3 or v > 0.6 else UNSTABLE, ""))
    assert b.status == NOT_MONOTONIC


def test_a_pocket_narrower_than_the_scan_spacing_is_not_seen():
    # the documented limit: between scan points 0.25 and 0.5 nothing is looked at before bisecting
    b = Bisection(0.0, 1.0, 0.01)
    drive(b, lambda v: (UNSTABLE if v > 0.7 or 0.30 < v < 0.32 else STABLE, ""))
    assert b.status == FOUND and b.critical_low <= 0.7 <= b.critical_high


def test_a_failed_run_fails_the_search_and_is_not_taken_for_the_criterion():
    b = Bisection(0.05, 0.30, 0.005)

    def outcome(v):
        if 0.14 < v < 0.16:
            return FAILED_RUN, "run failed: fmi2Error: NaN in der(x)"
        return threshold(0.13)(v)
    drive(b, outcome)
    assert b.status == FAILED and b.critical is None
    assert "NaN" in b.reason and "0.14" in b.reason
    assert b.runs < step_count(0.05, 0.30, 0.005)


def test_failed_first_batch_run_fails_even_if_the_others_agree():
    b = Bisection(0.05, 0.30, 0.005)
    drive(b, lambda v: (FAILED_RUN, "timed out") if v == 0.30 else (STABLE, ""))
    assert b.status == FAILED and "timed out" in b.reason


def test_step_count_is_the_run_budget():
    for tol in (0.1, 0.01, 0.001, 1e-5):
        b = Bisection(0.0, 1.0, tol)
        drive(b, threshold(0.123456))
        assert b.runs == step_count(0.0, 1.0, tol)
        assert b.runs == 5 + max(0, math.ceil(math.log2(0.25 / tol)))


def test_without_scan_it_is_plain_bisection():
    b = Bisection(0.0, 1.0, 1 / 64, scan=0)
    batches = drive(b, threshold(0.3))
    assert batches[0] == [0.0, 1.0] and b.runs == 2 + 6


@pytest.mark.parametrize("kwargs,match", [({"low": 1.0, "high": 0.5}, "above low"),
                                          ({"tolerance": 0.0}, "tolerance"),
                                          ({"scan": -1}, "scan")])
def test_bad_search_definition(kwargs, match):
    args = {"low": 0.0, "high": 1.0, "tolerance": 0.1, **kwargs}
    with pytest.raises(ValueError, match=match):
        Bisection(**args)


def test_judge_on_cases_rows():
    row = {"converter": "vsc1", "fault_verdict": "synchronized", "slips": 0}
    assert judge(row, {"fault_verdict": "synchronized"}) == (STABLE, "")
    assert judge(row, {"slips": 0, "fault_verdict": ["static error", "synchronized"]})[0] == STABLE
    out, why = judge(dict(row, slips=2), {"slips": 0})
    assert out == UNSTABLE and "slips = 2" in why
    assert judge(row, {"slips": 0}, status="failed", error="worker died")[0] == FAILED_RUN
    # a criterion without a value is a failure, never "unstable"
    assert judge({"converter": "vsc1", "fault_verdict": None},
                 {"fault_verdict": "synchronized"})[0] == FAILED_RUN
    # booleans are not numbers here
    assert judge({"converter": "v", "equilibrium_exists": True}, {"equilibrium_exists": 1})[0] \
        == UNSTABLE


def test_group_per_converter_shares_runs():
    g = SearchGroup(["vsc1", "vsc2"], 0.0, 1.0, 0.01, {"slips": 0})
    boundary = {"vsc1": 0.3, "vsc2": 0.7}
    values = []
    while not g.done:
        for v in g.pending():
            values.append(v)
            g.record(v, [{"converter": c, "slips": 0 if v > x else 1}
                         for c, x in boundary.items()])
    for c, x in boundary.items():
        s = g.searches[c]
        assert s.status == FOUND and s.critical_low <= x <= s.critical_high
    # the first batch is shared: 5 runs for both searches together
    assert len(values) == len(set(values)) == g.searches["vsc1"].runs + g.searches["vsc2"].runs - 5


def test_group_worst_is_stable_only_when_every_converter_is():
    g = SearchGroup(["vsc1", "vsc2"], 0.0, 1.0, 0.01, {"slips": 0}, per=search.WORST)
    while not g.done:
        for v in g.pending():
            g.record(v, [{"converter": "vsc1", "slips": 0 if v > 0.3 else 1},
                         {"converter": "vsc2", "slips": 0 if v > 0.7 else 1}])
    [(key, s)] = g.searches.items()
    assert key == "worst" and s.status == FOUND and s.critical_low <= 0.7 <= s.critical_high
