"""Why the ride-through toggles under Case A's `ag` fault with `pll_input = "dsogi"` at the
default thresholds (0.9 enter / 0.92 exit), and that it is the controller doing what it is set
to do, in both domains (`GridSync.Control.rideThrough`, shared by the two VSCs):

the converter's own ride-through current (i_q = -1 through the impedance to the fault) lifts
the terminal voltage it judges the exit on: the positive-sequence magnitude is about 0.86 p.u.
with the normal currents and about 0.92 with the ride-through current, a lift of about 0.06,
three times the 0.02 hysteresis. So the voltage rises above u_frt_exit *because* of the
ride-through, stays there for t_hold, the ride-through ends, the lift goes with it and the
voltage falls below u_frt_enter again a few ms later. The hold time only delays each exit.
A hysteresis wider than the lift (u_frt_exit above the supported magnitude) holds it through
the fault. The phasor VSC does the same on a balanced fault whose supported voltage sits in
the band (residual 0.6).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.cli import main

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not (ROOT / "fmus" / "EMT_VSC.fmu").is_file(), reason="needs the EMT FMUs"),
]
U_ENTER, U_EXIT = 0.9, 0.92          # the VSCs' defaults


def _run(tmp_path: Path, scenario: str, name: str, *sets: str) -> pd.DataFrame:
    out = tmp_path / name
    args = ["run", str(ROOT / "scenarios" / scenario), "--out", str(out), "--quiet",
            "--set", 'simulation.output.figures="none"']
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    return pd.read_csv(out / "results.csv")


def _edges(frt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row indices where the ride-through starts and where it ends."""
    d = np.diff(frt)
    return np.flatnonzero(d > 0) + 1, np.flatnonzero(d < 0) + 1


def test_the_ride_through_current_lifts_the_voltage_it_exits_on(tmp_path):
    df = _run(tmp_path, "emt/case_a_ag.toml", "dsogi", "simulation.stop=0.5",
              'converters.vsc1.pll_input="dsogi"')
    t, frt, u = df["time"].to_numpy(), df["vsc1.frt"].to_numpy(), df["vsc1.u_mag"].to_numpy()
    iq = df["vsc1.i_q"].to_numpy()
    starts, ends = _edges(frt)
    ends = ends[(t[ends] > 0.2) & (t[ends] < 0.5)]           # exits while the fault is on
    assert len(ends) >= 3, "the ride-through toggles while the fault is on"
    for k in ends:
        # the exit is judged on a magnitude above u_frt_exit with the ride-through current on
        assert u[k - 1] > U_EXIT and iq[k - 1] < -0.9, t[k]
        # the normal current is back: the magnitude falls below u_frt_enter and it starts again
        later = starts[starts > k]
        assert len(later) and t[later[0]] - t[k] < 0.01, t[k]
        assert u[k:later[0]].min() < U_ENTER, t[k]
    # the lift: the magnitude over the last 2 ms before each exit (ride-through current on)
    # against the lowest one right after it (normal current)
    on = np.mean([u[k - 20:k].mean() for k in ends])
    off = np.mean([u[k:starts[starts > k][0]].min() for k in ends])
    print(f"supported {on:.4f}, unsupported {off:.4f}")
    assert on - off > 2 * (U_EXIT - U_ENTER)                  # measured 0.922 against 0.861


def test_a_hysteresis_wider_than_the_lift_holds_it(tmp_path):
    df = _run(tmp_path, "emt/case_a_ag.toml", "wide", "simulation.stop=0.5",
              'converters.vsc1.pll_input="dsogi"',
              "converters.vsc1.parameters={u_frt_enter = 0.9, u_frt_exit = 0.95}")
    starts, ends = _edges(df["vsc1.frt"].to_numpy())
    assert len(starts) == 1 and len(ends) == 0               # on from inception to the end


def test_the_phasor_vsc_does_the_same_on_a_balanced_fault(tmp_path):
    # a residual of 0.6: the supported terminal voltage sits inside the 0.9 / 0.92 band
    sets = ("simulation.stop=0.7", "grid.fault.residual=0.6")
    df = _run(tmp_path, "case_a_srf.toml", "phasor", *sets)
    t = df["time"].to_numpy()
    _, ends = _edges(df["vsc1.frt"].to_numpy())
    assert np.sum((t[ends] > 0.2) & (t[ends] < 0.7)) >= 3
    wide = _run(tmp_path, "case_a_srf.toml", "phasor_wide", *sets,
                "converters.vsc1.parameters={u_frt_enter = 0.9, u_frt_exit = 0.96}")
    starts, ends = _edges(wide["vsc1.frt"].to_numpy())
    assert len(starts) == 1 and len(ends) == 0
