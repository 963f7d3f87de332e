"""Each compliance quantity on hand-made trajectories whose answer is known by construction.

Rows every 0.1 ms (the scenarios' output interval), fault 0.2 .. 0.7 s: a time found by scanning
rows is exact to one row, hence the 1e-4 s tolerances below.
"""
from __future__ import annotations

import math
import typing

import numpy as np
import pandas as pd
import pytest

from harness.analysis import compliance, verdicts
from harness.powersystem import ConverterData, Fault, GridData, PowerSystem
from harness.scenario.schema import ComplianceCheck

DT = 1e-4
T = np.round(np.arange(0.0, 1.2 + 1e-9, DT), 10)
F0, CLEAR = 0.2, 0.7
IN_FAULT = (T >= F0) & (T < CLEAR)
AFTER = T >= CLEAR
ROW = DT + 1e-9


def system(s_base_mva: float = 2.0) -> PowerSystem:
    return PowerSystem(s_base_mva=s_base_mva, f_nom=50.0,
                       grid=GridData(1.0, 0.1 + 0.3j, Fault(F0, CLEAR, 0.05)), bus_parent=(0,),
                       zb=(0.01 + 0.03j,), conv_bus=(1,), zt=(0.002 + 0.05j,),
                       converters=(ConverterData("vsc1", 1.0 + 0j, -1.0j),))


def frame(i_q=None, i_d=None, u_mag=None, f_pll=None) -> pd.DataFrame:
    i_q = np.zeros_like(T) if i_q is None else i_q
    i_d = np.where(IN_FAULT, 0.0, 1.0) if i_d is None else i_d
    u_mag = np.where(IN_FAULT, 0.4, 1.0) if u_mag is None else u_mag
    f_pll = np.full_like(T, 50.0) if f_pll is None else f_pll
    delta = 0.3 + 2 * np.pi * np.concatenate(
        [[0.0], np.cumsum(0.5 * (f_pll[1:] + f_pll[:-1] - 100.0) * np.diff(T))])
    return pd.DataFrame({"time": T, "vsc1.u_mag": u_mag, "vsc1.i_d": i_d, "vsc1.i_q": i_q,
                         "vsc1.f_pll": f_pll, "vsc1.delta": delta,
                         "vsc1.u_d": u_mag, "vsc1.u_q": np.zeros_like(T)})


def value(df, quantity, sys=None, ratings=None, **check):
    check = {"max": 1e9, **check}
    c = ComplianceCheck(quantity=quantity, **check)
    row = compliance.evaluate(df, sys or system(), ["vsc1"], [c], ratings)["vsc1"][0]
    return row


def test_iq_rise_time_of_a_first_order_response_is_tau_ln10():
    tau = 0.02
    s = np.clip(T - F0, 0.0, None)
    i_q = np.where(IN_FAULT, -(1.0 - np.exp(-s / tau)), 0.0)
    row = value(frame(i_q=i_q), "iq_rise_time_s")
    # 90 % of a first-order step: 1 - e^{-t/tau} = 0.9 -> t = tau ln 10 (the final value over the
    # last 20 ms of the fault is 1 - e^{-24} = 1 to 1e-10)
    assert row["value"] == pytest.approx(tau * math.log(10), abs=ROW)


def test_iq_rise_time_is_relative_to_the_pre_fault_value():
    # from -0.2 to -1.0: 90 % of the change is reached at -0.92
    i_q = np.where(IN_FAULT & (T >= F0 + 0.013), -1.0, np.where(IN_FAULT, -0.9, -0.2))
    assert value(frame(i_q=i_q), "iq_rise_time_s")["value"] == pytest.approx(0.013, abs=ROW)


def test_iq_settling_time_counts_the_last_exit_from_the_band():
    # overshoot to -1.5 for 50 ms, then -0.95 (band +-0.095), a dip to -0.8 at 0.30 .. 0.31 s
    i_q = np.where(IN_FAULT, -0.95, 0.0)
    i_q = np.where((T >= F0) & (T < F0 + 0.05), -1.5, i_q)
    assert value(frame(i_q=i_q), "iq_settling_time_s")["value"] == pytest.approx(0.05, abs=ROW)
    i_q = np.where((T >= 0.30) & (T < 0.31), -0.8, i_q)
    assert value(frame(i_q=i_q), "iq_settling_time_s")["value"] == pytest.approx(0.11, abs=ROW)
    # still outside at the end of the window: no settling time, the check fails with a reason
    i_q = np.where((T >= 0.69) & IN_FAULT, -0.5, np.where(IN_FAULT, -0.95, 0.0))
    row = value(frame(i_q=i_q), "iq_settling_time_s")
    assert row["value"] is None and not row["pass"] and "not settled" in row["reason"]


def test_k_factor_is_reactive_current_change_per_voltage_change():
    # 1.0 -> 0.4 p.u. and 0 -> -1.2 p.u.: K = -1.2 / -0.6 = 2
    i_q = np.where(IN_FAULT, -1.2, 0.0)
    assert value(frame(i_q=i_q), "k_factor")["value"] == pytest.approx(2.0, rel=1e-12)


def test_k_factor_is_on_the_converter_rating():
    # a 1 MVA converter on a 2 MVA system base: -0.6 p.u. of the system base is -1.2 of its own
    i_q = np.where(IN_FAULT, -0.6, 0.0)
    row = value(frame(i_q=i_q), "k_factor", ratings={"vsc1": 1.0})
    assert row["value"] == pytest.approx(2.0, rel=1e-12)


def test_p_recovery_time_ignores_a_momentary_crossing():
    # i_d ramps 0 -> 1 over 0.1 s after clearance: 90 % at 0.09 s; a spike to 1 at 20 ms before
    s = T - CLEAR
    i_d = np.where(AFTER, np.clip(s / 0.1, 0.0, 1.0), np.where(IN_FAULT, 0.0, 1.0))
    assert value(frame(i_d=i_d), "p_recovery_time_s")["value"] == pytest.approx(0.09, abs=ROW)
    i_d = np.where(AFTER & (s >= 0.02) & (s < 0.021), 1.0, i_d)
    assert value(frame(i_d=i_d), "p_recovery_time_s")["value"] == pytest.approx(0.09, abs=ROW)


def test_time_to_first_slip_of_a_constant_slip():
    # 5 Hz slip from inception: one cycle (2 pi) after 0.2 s
    f = np.where(IN_FAULT, 45.0, 50.0)
    row = value(frame(f_pll=f), "time_to_first_slip_s", min=0.1, max=None)
    assert row["value"] == pytest.approx(0.2, abs=ROW)
    assert row["pass"] and row["margin"] == pytest.approx(0.1, abs=ROW)
    v = verdicts.assess(frame(f_pll=f), system(), ["vsc1"])["vsc1"]
    assert v["time_to_first_slip_s"] == pytest.approx(0.2, abs=ROW)


def test_no_slip_is_none_and_passes_a_minimum_only():
    f = np.where(IN_FAULT, 50.0 + 3.0 * np.sin(2 * np.pi * 4 * (T - F0)), 50.0)   # ringing
    row = value(frame(f_pll=f), "time_to_first_slip_s", min=0.5, max=None)
    assert row["value"] is None and row["pass"] and row["margin"] is None
    assert not value(frame(f_pll=f), "time_to_first_slip_s", max=0.5)["pass"]
    assert verdicts.assess(frame(f_pll=f), system(), ["vsc1"])["vsc1"]["time_to_first_slip_s"] is None


def test_window_replaces_the_reference_instant():
    # reactive step at 0.5 s only: measured from a window starting there
    i_q = np.where((T >= 0.5) & IN_FAULT, -1.0, 0.0)
    row = value(frame(i_q=i_q), "iq_rise_time_s", window=[0.5, 0.7])
    assert row["value"] == pytest.approx(0.0, abs=ROW) and row["window"] == [0.5, 0.7]


@pytest.mark.parametrize("low,high,v,ok,margin", [
    (None, 0.03, 0.02, True, 0.01), (None, 0.03, 0.05, False, -0.02),
    (2.0, 6.0, 1.5, False, -0.5), (2.0, 6.0, 5.0, True, 1.0), (0.1, None, 0.3, True, 0.2)])
def test_judge_margin_is_the_distance_to_the_nearer_threshold(low, high, v, ok, margin):
    got_ok, got_margin = compliance.judge(v, "k_factor", low, high)
    assert got_ok is ok and got_margin == pytest.approx(margin)


def test_no_response_fails_with_a_reason():
    row = value(frame(), "iq_rise_time_s")
    assert row["value"] is None and not row["pass"] and "no reactive-current response" in row["reason"]


def test_table_names_value_threshold_margin_and_result():
    i_q = np.where(IN_FAULT, -1.2, 0.0)
    c = [ComplianceCheck(name="K", quantity="k_factor", min=2.5)]
    lines = compliance.table(compliance.evaluate(frame(i_q=i_q), system(), ["vsc1"], c))
    assert lines[0].split() == ["converter", "check", "quantity", "value", "threshold", "margin",
                                "result"]
    assert lines[1].split() == ["vsc1", "K", "k_factor", "2", ">=", "2.5", "-0.5", "FAIL"]


def test_the_schema_offers_exactly_the_computed_quantities():
    offered = typing.get_args(ComplianceCheck.model_fields["quantity"].annotation)
    assert offered == compliance.QUANTITIES
