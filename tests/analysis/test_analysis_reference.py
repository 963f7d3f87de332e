"""The monolithic reference against analytic solutions and the VSC model's own definitions."""
from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from harness.powersystem import operating as network
from harness.analysis import reference, verdicts
from harness.powersystem import ConverterData, Fault, GridData, PowerSystem
from paper_systems import case_a

VSC_MO = Path(__file__).resolve().parents[2] / "modelica" / "GridSync" / "VSC.mo"


def stiff(fault: Fault | None, freq_offset_hz: float = 0.0, **parameters) -> PowerSystem:
    """One converter on an ideal source: no impedance anywhere, so u = E whatever the current."""
    return PowerSystem(1.0, 50.0, GridData(1.0, 0j, fault, freq_offset_hz), (0,), (0j,), (1,), (0j,),
                       (ConverterData("vsc1", 1.0 + 0j, -1.0j, parameters=dict(parameters)),))


def test_pll_phase_step_matches_the_linear_loop():
    # small phase jump theta: error e = theta - delta obeys e'' + kp e' + ki e = 0 (U = 1,
    # sin e ~ e), e(0) = theta, e'(0) = -kp theta (the proportional path acts at once):
    # E(s) = theta s / (s^2 + kp s + ki) -> e(t) = theta (r1 e^{r1 t} - r2 e^{r2 t}) / (r1 - r2)
    theta, t0 = 0.01, 0.1
    system = stiff(Fault(t0, 10.0, residual=1.0, phase_jump=theta))
    df = reference.simulate(system, 0.35)
    kp, ki = 150.0, 2500.0
    r1, r2 = np.roots([1.0, kp, ki])
    t = df["time"].to_numpy()
    s = np.clip(t - t0, 0, None)
    e = theta * (r1 * np.exp(r1 * s) - r2 * np.exp(r2 * s)) / (r1 - r2)
    delta_lin = np.where(t >= t0, theta - e, 0.0)
    # the linearization error of sin(e) is e^3/6 ~ 2e-7 of theta = 0.01 (relative 1.7e-5):
    # 1e-6 rad keeps a margin over it and over the integration tolerance
    np.testing.assert_allclose(df["vsc1.delta"].to_numpy(), delta_lin, atol=1e-6)
    # no fault ride-through: |u| stays 1
    assert df["vsc1.frt"].max() == 0.0


def test_held_inputs_delay_the_event_to_the_next_communication_point():
    # emulated co-simulation with a 1 ms step on an ideal source: the phase jump at 0.1005 s
    # reaches the converter at the communication point 0.101 s; since u does not depend on the
    # current here, holding changes nothing else: the linear step response, shifted
    theta, t_jump, h = 0.01, 0.1005, 1e-3
    system = stiff(Fault(t_jump, 10.0, residual=1.0, phase_jump=theta))
    df = reference.simulate(system, 0.3, hold=h)
    kp, ki = 150.0, 2500.0
    r1, r2 = np.roots([1.0, kp, ki])
    t = df["time"].to_numpy()
    s = np.clip(t - 0.101, 0, None)
    e = theta * (r1 * np.exp(r1 * s) - r2 * np.exp(r2 * s)) / (r1 - r2)
    # same tolerance as the undelayed step response above
    np.testing.assert_allclose(df["vsc1.delta"], np.where(t >= 0.101, theta - e, 0.0), atol=1e-6)


def test_frequency_offset_is_tracked_without_error():
    # a type-2 loop started at rest on a 0.5 Hz offset: delta = 2 pi df t, f_pll = 50.5 Hz
    df = reference.simulate(stiff(None, freq_offset_hz=0.5), 0.2)
    t = df["time"].to_numpy()
    np.testing.assert_allclose(df["vsc1.delta"], 2 * np.pi * 0.5 * t, atol=1e-8)
    np.testing.assert_allclose(df["vsc1.f_pll"], 50.5, atol=1e-8)


def test_current_lag_and_frt_timing():
    # dip to 0.5 p.u. at 0.1 s: the controller samples its input just before each instant, so
    # FRT starts at the next sample 0.1 + Ts, and i_q follows -1 with Tc from there; cleared at
    # 0.2 s, |u| = 1 > u_frt_exit from the sample 0.2 + Ts, FRT ends t_hold after it
    tc, t_hold, ts = 0.24e-3, 0.01, 1e-4
    system = stiff(Fault(0.1, 0.2, residual=0.5), Tc=tc, t_hold=t_hold)
    df = reference.simulate(system, 0.25, output_interval=2e-5)
    t = df["time"].to_numpy()
    frt = df["vsc1.frt"].to_numpy()
    assert t[np.argmax(frt > 0)] == pytest.approx(0.1 + ts, abs=1e-9)
    last_in_frt = t[len(frt) - 1 - np.argmax(frt[::-1] > 0)]
    assert last_in_frt == pytest.approx(0.2 + ts + t_hold - 2e-5, abs=1e-9)
    m = (t >= 0.1 + ts) & (t < 0.2)
    s = t[m] - (0.1 + ts)
    # first-order lag from 0 to -1 (q) and 1 to 0 (d): exact exponentials
    np.testing.assert_allclose(df["vsc1.i_q"][m], -(1 - np.exp(-s / tc)), atol=1e-8)
    np.testing.assert_allclose(df["vsc1.i_d"][m], np.exp(-s / tc), atol=1e-8)


def test_ideal_current_control_follows_the_references_at_the_sample():
    system = stiff(Fault(0.1, 0.2, residual=0.5), Tc=0.0)
    df = reference.simulate(system, 0.15, output_interval=1e-4)
    m = df["time"] >= 0.1 + 1e-4 - 1e-9
    np.testing.assert_allclose(df["vsc1.i_q"][m], -1.0, atol=0)
    np.testing.assert_allclose(df["vsc1.i_d"][m], 0.0, atol=0)


def test_current_rating_reactive_priority_in_frt():
    # K-factor: iq = -K (1 - u_mag) = -2*(1 - 0.2) = -1.6, limited to I_max = 1.2; i_d = 0.5
    # asked but only sqrt(1.2^2 - 1.2^2) = 0 left
    system = stiff(Fault(0.05, 1.0, residual=0.2), use_K_factor=True, id_fault=0.5, Tc=0.0)
    df = reference.simulate(system, 0.06)
    last = df.iloc[-1]
    assert last["vsc1.i_q"] == pytest.approx(-1.2)
    assert last["vsc1.i_d"] == pytest.approx(0.0)


@pytest.mark.slow
def test_ffc_estimate_is_exact_for_a_constant_offset():
    # single converter, quasi-static network: a is independent of delta, so u_q sweeps exactly
    # a +- U_g over a slip and (max + min)/2 = a up to the sampling of the extremes
    # (U_g (1 - cos(w Ts / 2)) ~ 1e-7 p.u. at 20 Hz slip)
    system = case_a(sync_method=5)
    df = reference.simulate(system, 0.75)
    v = verdicts.assess(df, system, ["vsc1"])["vsc1"]
    assert v["a_hat"] == pytest.approx(network.offset_terms(system, "fault")[0], abs=1e-5)
    assert v["fault"]["verdict"] == verdicts.SYNCHRONIZED


@pytest.mark.slow
def test_srf_pll_loses_synchronism_and_freezing_keeps_a_static_error():
    srf = verdicts.assess(reference.simulate(case_a(0), 0.7), case_a(0), ["vsc1"])["vsc1"]
    assert srf["fault"]["verdict"] == verdicts.LOSS_OF_SYNCHRONISM
    df = reference.simulate(case_a(1), 0.7)
    frozen = verdicts.assess(df, case_a(1), ["vsc1"])["vsc1"]
    assert frozen["fault"]["verdict"] == verdicts.STATIC_ERROR
    # frozen one sample into the fault: the frequency is held (the integrator's value) ...
    f = df["vsc1.f_pll"][(df["time"] > 0.2005) & (df["time"] < 0.7)]
    assert np.ptp(f) < 1e-9
    # ... and u_q = -U_g sin(delta) + a with the single converter's constant offset (eq. 7),
    # the currents being at their fault values long before the end (Tc = 0.24 ms)
    a = network.offset_terms(case_a(), "fault")[0]
    last = df[df["time"] < 0.7].iloc[-1]
    assert last["vsc1.u_q"] == pytest.approx(-0.05 * math.sin(last["vsc1.delta"]) + a, abs=1e-9)


def _mo_defaults(text: str) -> dict[str, str]:
    pat = re.compile(r"parameter\s+(Real|Integer|Boolean)\s+(\w+)(?:\([^)]*\))?\s*=\s*([^\s\"]+)\s*\"")
    return {m.group(2): m.group(3) for m in pat.finditer(text)}


@pytest.mark.skipif(not VSC_MO.exists(), reason="VSC.mo is not in this tree")
def test_parameters_match_the_vsc_model():
    # the public parameters: those before the protected section
    mo = _mo_defaults(VSC_MO.read_text().split("protected", 1)[0])
    ours = {f.name: f.default for f in reference.fields(reference.VSCParameters)}
    assert set(mo) == set(ours), "the reference and VSC.mo disagree on the parameter names"
    for name, text in mo.items():
        value = {"true": True, "false": False}.get(text, None)
        value = float(text) if value is None else value
        assert ours[name] == pytest.approx(value, rel=1e-15), name


def test_bad_parameters_are_reported():
    with pytest.raises(reference.ReferenceError, match="Ts = 0"):
        reference.simulate(stiff(None, Ts=0.0), 0.1)
    with pytest.raises(reference.ReferenceError, match="u_frt_exit"):
        reference.simulate(stiff(None, u_frt_exit=0.5), 0.1)
    with pytest.raises(reference.ReferenceError, match="unknown converters"):
        reference.simulate(stiff(None), 0.1, parameters={"vsc7": {"kp": 1.0}})


@pytest.mark.slow
def test_emulated_coupling_error_is_first_order_held_and_second_order_extrapolated():
    # Case A slipping for 0.1 s after the fault: the held-input scheme converges with order 1,
    # linear extrapolation of the inputs with order 2 (the Taylor order of the input error);
    # observed orders within 0.3 of that (pre-asymptotic range of a 0.1 s slip)
    system = case_a()
    exact = reference.simulate(system, 0.3)
    errors = {0: [], 1: []}
    steps = (400e-6, 200e-6)
    for order in errors:
        for h in steps:
            emu = reference.simulate(system, 0.3, hold=h, hold_order=order)
            errors[order].append(np.max(np.abs(emu["vsc1.delta"] - exact["vsc1.delta"])))
    p0 = math.log2(errors[0][0] / errors[0][1])
    p1 = math.log2(errors[1][0] / errors[1][1])
    assert abs(p0 - 1) < 0.3 and abs(p1 - 2) < 0.3, (errors, p0, p1)
    assert errors[1][1] < errors[0][1] / 10


def test_start_at_rest_stays_at_rest():
    # Case B without its fault, from the steady-state angles: nothing may move (the first
    # controller sample is at Ts, the currents start at their rated normal references)
    b = case_b_no_fault()
    df = reference.simulate(b, 0.05, output_interval=1e-3)
    d0 = network.steady_state_angles(b)
    for k, name in enumerate(("vsc1", "vsc2")):
        np.testing.assert_allclose(df[f"{name}.delta"], d0[k], atol=1e-9)
        np.testing.assert_allclose(df[f"{name}.f_pll"], 50.0, atol=1e-9)
        np.testing.assert_allclose(df[f"{name}.i_d"], 0.5, atol=1e-12)


def case_b_no_fault() -> PowerSystem:
    from paper_systems import case_b
    b = case_b()
    return dataclasses.replace(b, grid=GridData(1.0, b.grid.zg, None))


@pytest.mark.slow
def test_case_b_ffc_reproduces_table_ii_within_ten_percent():
    # two converters: a_k depends on delta_1 - delta_2, which moves while both slip, so the
    # (max + min)/2 estimate is no longer exact (the paper: 0.4 % and 5.6 %); the bound
    from paper_systems import case_b
    system = case_b(sync_method=5)
    v = verdicts.assess(reference.simulate(system, 0.75), system, ["vsc1", "vsc2"])
    for name in ("vsc1", "vsc2"):
        assert v[name]["fault"]["verdict"] == verdicts.SYNCHRONIZED
        assert 0 < v[name]["a_rel_error"] < 0.10
