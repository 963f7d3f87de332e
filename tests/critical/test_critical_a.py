"""`scenarios/critical_a.toml` end to end on the Dask runner: the must-show values.

Independent references: the existence boundary of eq. 12 (|a| = 0.1029 p.u. on Case A, from
the network algebra), the single-run verdicts (loss of synchronism at 0.12 p.u., synchronized
at 0.15 p.u.), and the time to the first slip of the full 0.5 s fault from the same campaign's
grid case: a fault cleared before the first slip cannot have slipped during the fault, so the
critical clearing time minus the inception is at most that time (one output row, 0.1 ms, of
quantization); it equals it here because a PLL that has not slipped by clearance recovers.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from harness.campaign.search import step_count
from harness.cli import main

ROOT = Path(__file__).resolve().parents[2]
ROW = 1e-4


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("critical_a") / "out"
    assert main(["run", str(ROOT / "scenarios" / "critical_a.toml"), "--out", str(out),
                 "--workers", "2", "--quiet"]) == 0
    yield out, pd.read_csv(out / "critical.csv"), pd.read_csv(out / "cases.csv")
    shutil.rmtree(out, ignore_errors=True)


def row(df, search, method):
    sel = df[(df["search"] == search) & (df["converters.vsc1.sync_method"] == method)]
    assert len(sel) == 1
    return sel.iloc[0]


@pytest.mark.slow
def test_critical_residual_voltage_of_the_srf_pll(campaign):
    _, crit, _ = campaign
    r = row(crit, "critical residual voltage", "srf")
    assert r["status"] == "found" and r["stable_side"] == "high"
    assert 0.12 <= r["critical_low"] < r["critical_high"] <= 0.15
    assert r["critical_high"] - r["critical_low"] <= 0.005 + 1e-12
    assert r["critical"] > 0.1029            # above eq. 12's existence boundary
    assert r["runs"] == step_count(0.05, 0.3, 0.005) == 9


@pytest.mark.slow
def test_ffc_pll_is_stable_at_both_bounds(campaign):
    _, crit, cases = campaign
    r = row(crit, "critical residual voltage", "ffc")
    assert r["status"] == "stable_at_both_bounds" and r["runs"] == 5
    assert pd.isna(r["critical"])
    # at 0.05 p.u. there is no equilibrium: it slips once, estimates a and resynchronizes
    c = cases[(cases["grid.fault.residual"] == 0.05)
              & (cases["converters.vsc1.sync_method"] == "ffc")].iloc[0]
    assert c["fault_verdict"] == "synchronized" and not c["equilibrium_exists"]
    assert c["slips"] == 1


@pytest.mark.slow
def test_longest_fault_without_a_slip_for_the_srf_pll(campaign):
    out, crit, cases = campaign
    r = row(crit, "longest fault without a slip", "srf")
    assert r["status"] == "found" and r["stable_side"] == "low"
    assert r["grid.fault.residual"] == 0.05
    assert r["critical_high"] - r["critical_low"] <= 0.005 + 1e-12
    assert r["runs"] == step_count(0.21, 0.7, 0.005) == 10
    full = cases[(cases["grid.fault.residual"] == 0.05)
                 & (cases["converters.vsc1.sync_method"] == "srf")].iloc[0]
    t_slip = full["time_to_first_slip_s"]
    assert full["slips"] > 0 and 0.1 < t_slip < 0.5
    assert r["critical_low"] - 0.2 <= t_slip + ROW
    assert r["critical_low"] - 0.2 - ROW <= t_slip <= r["critical_high"] - 0.2 + ROW
    assert (out / "critical.parquet").exists() and (out / "maps" / "vsc1.png").exists()
    # 10 grid cases + 7 + 3 + 9 search steps of their own (each search's bounds at residual
    # 0.05 / 0.3 and the full fault at 0.7 s are grid cases): 29 runs, one record each
    assert len((out / "cases.jsonl").read_text().splitlines()) == 29
    for col in ("compliance_pass", "time_to_first_slip_s", "iq_rise_time_s", "k_factor"):
        assert col in cases.columns


@pytest.mark.slow
def test_compliance_columns_of_the_cases(campaign):
    _, _, cases = campaign
    srf = cases[cases["converters.vsc1.sync_method"] == "srf"].set_index("grid.fault.residual")
    # the scenario's checks: rise time <= 0.03 s (default Tc: 2.3 * 0.24 ms after the first
    # sample, to one row) and no slip within 1 s of inception
    assert (srf["iq_rise_time_s"] <= 0.24e-3 * 2.303 + 2e-4 + 1e-9).all()
    assert not srf.loc[0.05, "compliance_pass"] and srf.loc[0.05, "time_to_first_slip_s"] > 0
    assert srf.loc[0.15, "compliance_pass"] and pd.isna(srf.loc[0.15, "time_to_first_slip_s"])
    assert srf["k_factor"].isna().all()          # no k_factor check in the scenario
