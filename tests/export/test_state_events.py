"""State events (zero crossings located inside the RK4 step) and pre() of continuous
variables, exported from tests/export/models/events/Events.mo; expectations by hand.

Tolerances: free fall and x = t^2 are polynomials of degree <= 2 in t, which RK4
integrates exactly (up to rounding, ~1e-15), so the only error left is the location
of the crossing: the runtime brackets it to 1e-13 of the internal step (1e-16 s at
maxInternalStep = 1e-3) and takes the bracket's right end. The issue's bounds (1e-9
for the ball, 1e-10 s for the crossing) are therefore met with a wide margin.
"""
from __future__ import annotations

import math
import warnings
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from harness.export.frontend import ModelicaError, load_model
from harness.export.pipeline import export

from backend_support import Driver

EVENTS = Path(__file__).parent / "models" / "events" / "Events.mo"
MODELS = ("Ball", "Square", "SquareAlgorithm", "SquareNoEvent")
G, E, H0 = 9.81, 0.8, 1.0


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("events")
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a C compiler warning fails the tests
        return {m: export(EVENTS, f"Events.{m}", out / f"{m}.fmu") for m in MODELS}


@pytest.mark.parametrize("model", MODELS)
def test_every_fmu_validates_and_simulates(fmus, model):
    assert validate_fmu(str(fmus[model])) == []
    res = fmpy.simulate_fmu(str(fmus[model]))      # its DefaultExperiment
    assert res["time"][-1] == pytest.approx(1.0 if "Square" in model else 3.0)


def _ball_closed_form(n_bounces: int):
    """Impact times t_k and impact speeds w_k: free fall from H0, w_1 = g t_1 with
    t_1 = sqrt(2 H0/g); bounce k leaves at E^k w_1 and lands 2 E^k w_1/g later."""
    t1 = math.sqrt(2 * H0 / G)
    times, speeds = [t1], [G * t1]
    for k in range(1, n_bounces):
        times.append(times[-1] + 2 * E**k * G * t1 / G)
        speeds.append(E**k * G * t1)
    return times, speeds


def _height(t: float, times, speeds) -> float:
    if t < times[0]:
        return H0 - 0.5 * G * t * t
    k = max(i for i, tk in enumerate(times) if tk <= t)
    up = E * speeds[k]
    s = t - times[k]
    return up * s - 0.5 * G * s * s


def test_bouncing_ball_against_closed_form(fmus, tmp_path):
    times, speeds = _ball_closed_form(6)     # six impacts before t = 3 s (the 6th at 2.88 s)
    d = Driver(fmus["Ball"], tmp_path)
    try:
        d.init()
        assert d.get("maxInternalStep") == 1e-3
        seen = {}
        n, h = 0, 1e-2
        while d.time < 3.0 - 1e-12:
            d.fmu.doStep(d.time, (n + 1) * h - d.time)
            n += 1
            d.time = n * h
            b = d.get("bounces")
            if b and b not in seen:
                seen[b] = (d.get("t_bounce"), d.get("v_impact"))
            assert d.get("height") == pytest.approx(_height(d.time, times, speeds), abs=1e-9), d.time
        assert sorted(seen) == [1, 2, 3, 4, 5, 6]
        for k, (t_b, v_b) in seen.items():
            assert t_b == pytest.approx(times[k - 1], abs=1e-9)
            # pre(v): the left limit, the speed just before the impact (downwards)
            assert v_b == pytest.approx(-speeds[k - 1], abs=1e-9)
    finally:
        d.close()


def test_bouncing_ball_apex_heights(fmus, tmp_path):
    """The apex after impact k is at t_k + E w_k/g with height (E w_k)^2/(2g) = E^(2k) H0."""
    times, speeds = _ball_closed_form(4)
    d = Driver(fmus["Ball"], tmp_path)
    try:
        d.init()
        for k in range(3):
            apex = times[k] + E * speeds[k] / G
            d.step(apex - d.time)
            d.time = apex
            assert d.get("height") == pytest.approx(E ** (2 * (k + 1)) * H0, abs=1e-9)
    finally:
        d.close()


def test_when_on_continuous_relation_fires_at_the_crossing(fmus):
    # der(x) = 2 t, x(0) = 0: x = t^2 crosses 0.5 at sqrt(0.5), between the internal step
    # boundaries 0.707 and 0.708; both the when-condition and Boolean high = x > 0.5
    # (seen through edge(high)) are located there
    res = fmpy.simulate_fmu(str(fmus["Square"]))
    assert res["t_when"][-1] == pytest.approx(math.sqrt(0.5), abs=1e-10)
    assert res["t_edge"][-1] == pytest.approx(math.sqrt(0.5), abs=1e-10)


def test_relation_in_an_algorithm_setting_an_integer_is_located(fmus):
    res = fmpy.simulate_fmu(str(fmus["SquareAlgorithm"]))
    assert res["t_level"][-1] == pytest.approx(math.sqrt(0.5), abs=1e-10)


def test_noevent_keeps_the_step_boundary(fmus):
    # noEvent(x > 0.5): no search; seen at the first internal boundary after sqrt(0.5)
    res = fmpy.simulate_fmu(str(fmus["SquareNoEvent"]))
    assert res["t_noevent"][-1] == pytest.approx(0.708, abs=1e-12)


def test_location_independent_of_the_communication_step(fmus, tmp_path):
    for h in (1e-2, 3e-3, 0.1):
        d = Driver(fmus["Square"], tmp_path, name=f"sq{h}")
        try:
            d.init()
            n = 0
            while d.time < 1.0 - 1e-12:
                n += 1
                t_next = min(n * h, 1.0)
                d.fmu.doStep(d.time, t_next - d.time)
                d.time = t_next
            assert d.get("t_when") == pytest.approx(math.sqrt(0.5), abs=1e-10)
        finally:
            d.close()


def test_only_models_with_state_events_ship_the_event_runtime(fmus, tmp_path):
    with zipfile.ZipFile(fmus["Ball"]) as zf:
        assert b"gs_zc_locate" in zf.read("sources/gridsync_runtime.c")
    lag = export(Path(__file__).parent / "models" / "e2e" / "E2E.mo", "E2E.Lag", tmp_path / "Lag.fmu")
    with zipfile.ZipFile(lag) as zf:
        text = zf.read("sources/gridsync_runtime.c")
    assert b"gs_zc_locate" not in text and b"GS_STATE_EVENTS" not in text


def test_zero_crossings_found_by_the_front_end():
    ball = load_model(EVENTS, "Events.Ball")
    assert [(r.op, r.left.name) for r in ball.zero_crossings] == [("<=", "h")]
    assert ball.pre_continuous == ["v"]
    assert load_model(EVENTS, "Events.SquareNoEvent").zero_crossings == []


def test_pre_of_continuous_outside_when_is_an_error():
    with pytest.raises(ModelicaError) as info:
        load_model(EVENTS, "Events.PreInEquation")
    msg = str(info.value)
    line = next(k for k, text in enumerate(EVENTS.read_text().splitlines(), 1) if "y = pre(x);" in text)
    assert msg.startswith(f"{EVENTS}:{line}: pre(x): 'x' is continuous"), msg
    assert "only inside a when-clause" in msg
