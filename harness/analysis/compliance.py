"""Grid-code compliance: quantities per converter from a run's trajectories, judged against a
profile of thresholds (value, threshold, margin, pass).

The currents are the converter's own `i_d` (active) and `i_q` (reactive) monitors, in its PLL
frame, scaled to p.u. of its rating; the voltage is `u_mag`. This judges the converter's control
response, which is what rise and settling times ask for: on a weak grid the terminal voltage's
angle jumps at inception (`U = E + Z I` with `|Z I|` much larger than the residual `E`), so
currents in the frame of the terminal voltage would show a "reactive current" at once, before the
converter has done anything. With the PLL aligned (`u_q = 0`) the two frames agree. Negative
`i_q` is reactive power injection (the reference VSC's convention, `Q = -u_d i_q`).

Each quantity has a reference instant `t0` and a window `[t0, t1)`: by default the fault
(inception to clearance) for the reactive-current quantities, clearance to the end of the run for
`p_recovery_time_s`, inception to the end for `time_to_first_slip_s`; a check's `window = [t0,
t1]` (s) replaces it. Pre-fault values are means over the `PRE_S` before the fault inception (or
before `t0` without a fault); final values are means over the last `FINAL_S` of the window.

- `iq_rise_time_s = t_90 - t0`, `t_90` the first row with `(i_q - i_q,pre) / (i_q,final -
  i_q,pre) >= 0.9`;
- `iq_settling_time_s = t_s - t0`, `t_s` the row after the last one outside
  `|i_q - i_q,final| <= 0.1 |i_q,final|` (0 when none is outside, none if the last is);
- `k_factor = (i_q,final - i_q,pre) / (u_mag,final - u_mag,pre)`: p.u. reactive current per p.u.
  voltage change, positive when the converter injects more reactive power as the voltage dips;
- `p_recovery_time_s = t_p - t0`, `t_p` the first row from which `i_d >= 0.9 i_d,pre` holds to
  the end of the window (a momentary crossing while the PLL still slips does not count);
- `time_to_first_slip_s`: `harness.analysis.verdicts.time_to_first_slip` from `t0`; none (no
  slip) counts as infinitely long for a `min` threshold.

A quantity that cannot be formed (no reactive-current change, no pre-fault active current, no
rows) has value None and fails its check with the reason.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from harness.analysis import verdicts
from harness.powersystem import PowerSystem

QUANTITIES = ("iq_rise_time_s", "iq_settling_time_s", "k_factor", "p_recovery_time_s",
              "time_to_first_slip_s")
#: s, span before the fault over which pre-fault values are averaged: several controller
#: samples of a settled converter, short against any pre-fault time of the scenarios
PRE_S = 0.02
#: s, span at the end of the window over which final values are averaged (at most
#: `FINAL_FRACTION` of the window), long enough to average out a residual PLL ringing of a few Hz
#: over part of a cycle without reaching back into the step response of a 0.5 s fault
FINAL_S = 0.02
FINAL_FRACTION = 0.1
RISE_FRACTION = 0.9
SETTLE_BAND = 0.1
RECOVERY_FRACTION = 0.9
#: p.u., smallest change of reactive current, voltage or pre-fault active current a ratio is
#: formed from: below it the ratio is noise, not a response
MIN_CHANGE = 1e-3


def _mean_before(t, x, t_end, span):
    m = (t < t_end) & (t >= t_end - span)
    if not np.any(m):
        m = t < t_end
        if not np.any(m):
            return None
        return float(x[m][-1])
    return float(np.mean(x[m]))


def _mean_final(t, x):
    span = min(FINAL_S, FINAL_FRACTION * float(t[-1] - t[0])) if len(t) > 1 else 0.0
    return float(np.mean(x[t >= t[-1] - span]))


def _column(results: pd.DataFrame, name: str, var: str, required: bool = True):
    col = f"{name}.{var}"
    if col in results.columns:
        return results[col].to_numpy(dtype=float)
    if required:
        raise verdicts.ResultsError(f"results: no column {col!r}")
    return None


def converter_signals(results: pd.DataFrame, name: str, scale: float = 1.0):
    """(|u|, i_d, i_q) of a converter, currents times `scale`."""
    u, i_d, i_q = (_column(results, name, v) for v in ("u_mag", "i_d", "i_q"))
    return u, scale * i_d, scale * i_q


def default_window(quantity: str, system: PowerSystem, t_end: float) -> tuple[float, float] | None:
    f = system.grid.fault
    if f is None:
        return None
    if quantity == "p_recovery_time_s":
        return (f.clear, t_end)
    if quantity == "time_to_first_slip_s":
        return (f.start, t_end)
    return (f.start, f.clear)


def quantity(name: str, t: np.ndarray, signals: dict, t0: float, t1: float,
             t_pre: float) -> tuple[float | None, str]:
    """Value of one quantity over [t0, t1) and a reason when it is None."""
    m = (t >= t0) & (t < t1)
    if np.count_nonzero(m) < 2:
        return None, f"fewer than 2 rows in the window [{t0:g}, {t1:g}) s"
    tw = t[m]
    if name == "time_to_first_slip_s":
        value = verdicts.time_to_first_slip(tw, signals["rel_angle"][m], t0)
        return value, "" if value is not None else "no slip"
    if name == "p_recovery_time_s":
        ip = signals["i_d"]
        pre = _mean_before(t, ip, t_pre, PRE_S)
        if pre is None or abs(pre) < MIN_CHANGE:
            return None, "no pre-fault active current"
        ok = ip[m] * math.copysign(1.0, pre) >= RECOVERY_FRACTION * abs(pre)
        bad = np.nonzero(~ok)[0]
        if len(bad) == 0:
            return 0.0, ""
        if bad[-1] == len(tw) - 1:
            return None, f"active current below {RECOVERY_FRACTION:.0%} of its pre-fault value " \
                         f"{pre:+.4g} p.u. at the end of the window"
        return float(tw[bad[-1] + 1] - t0), ""
    ir = signals["i_q"]
    pre = _mean_before(t, ir, t_pre, PRE_S)
    final = _mean_final(tw, ir[m])
    if pre is None:
        return None, "no rows before the window"
    change = final - pre
    if name == "k_factor":
        u = signals["u"]
        du = _mean_final(tw, u[m]) - _mean_before(t, u, t_pre, PRE_S)
        if abs(du) < MIN_CHANGE:
            return None, f"voltage change {du:+.2g} p.u. too small"
        return change / du, ""
    if abs(change) < MIN_CHANGE:
        return None, f"no reactive-current response (change {change:+.2g} p.u.)"
    if name == "iq_rise_time_s":
        hit = np.nonzero((ir[m] - pre) / change >= RISE_FRACTION)[0]
        if len(hit) == 0:
            return None, f"never reached {RISE_FRACTION:.0%} of the final change"
        return float(tw[hit[0]] - t0), ""
    if name == "iq_settling_time_s":
        out = np.nonzero(np.abs(ir[m] - final) > SETTLE_BAND * abs(final))[0]
        if len(out) == 0:
            return 0.0, ""
        if out[-1] == len(tw) - 1:
            return None, "not settled at the end of the window"
        return float(tw[out[-1] + 1] - t0), ""
    raise ValueError(f"unknown compliance quantity {name!r}")


def judge(value: float | None, quantity_name: str, low: float | None, high: float | None):
    """(pass, margin): margin > 0 inside the thresholds (the distance to the nearer one)."""
    v = value
    if v is None and quantity_name == "time_to_first_slip_s":
        v = math.inf
    if v is None:
        return False, None
    margins = ([v - low] if low is not None else []) + ([high - v] if high is not None else [])
    margin = min(margins)
    return bool(margin >= 0), (None if math.isinf(margin) else float(margin))


def unreliable(entry: dict | None) -> str | None:
    """Why a converter's trajectories cannot be judged, from its `verdicts.assess` entry: a
    window is numerically unstable (the step cannot resolve the run); None when they can."""
    if not entry or not any(isinstance(w, dict) and w.get("verdict") == verdicts.NUMERICALLY_UNSTABLE
                            for w in entry.values()):
        return None
    return (entry.get("numerically_unstable") or {}).get("reason") or verdicts.NUMERICALLY_UNSTABLE


@np.errstate(invalid="ignore", divide="ignore", over="ignore")
def evaluate(results: pd.DataFrame, system: PowerSystem, converters: list[str], checks: list,
             ratings: dict[str, float] | None = None, judged: dict | None = None) -> dict:
    """`{converter: [{"name", "quantity", "value", "min", "max", "pass", "margin", "window",
    "reason"}, ...]}`; `checks` are `harness.scenario.schema.ComplianceCheck`s; `ratings` (MVA)
    scale the currents to the converter's own base (default: the system base). With the run's
    verdicts (`judged`, from `verdicts.assess`), a numerically unstable converter's checks are
    not assessed and fail, with the reason: its quantities would be artefacts of the step."""
    t = results["time"].to_numpy(dtype=float)
    out: dict = {}
    f_grid = system.f_nom + system.grid.freq_offset_hz
    for name in converters:
        why = unreliable((judged or {}).get(name))
        if why is not None:
            out[name] = [_row(c, None, False, None, None, f"not assessed: {why}") for c in checks]
            continue
        scale = system.s_base_mva / ratings[name] if ratings and name in ratings else 1.0
        try:
            u, i_d, i_q = converter_signals(results, name, scale)
            f_dev = _column(results, name, "f_pll") - f_grid
        except verdicts.ResultsError as exc:
            out[name] = [_row(c, None, False, None, None, f"not assessed: {exc}") for c in checks]
            continue
        delta = _column(results, name, "delta", required=False)
        signals = {"u": u, "i_d": i_d, "i_q": i_q,
                   "rel_angle": verdicts.relative_angle(t, delta, f_dev, system)}
        rows = []
        for c in checks:
            window = tuple(c.window) if c.window else default_window(c.quantity, system,
                                                                      float(t[-1]) + 1e-12)
            if window is None:
                rows.append(_row(c, None, False, None, None, "no fault and no window"))
                continue
            t_pre = system.grid.fault.start if system.grid.fault is not None else window[0]
            value, reason = quantity(c.quantity, t, signals, window[0], window[1], t_pre)
            ok, margin = judge(value, c.quantity, c.min, c.max)
            rows.append(_row(c, value, ok, margin, window, reason))
        out[name] = rows
    return out


def _row(check, value, ok, margin, window, reason) -> dict:
    return {"name": check.name or check.quantity, "quantity": check.quantity,
            "value": verdicts._json(value), "min": check.min, "max": check.max, "pass": bool(ok),
            "margin": margin, "window": list(window) if window else None, "reason": reason}


def all_pass(compliance: dict, converter: str | None = None) -> bool | None:
    """Whether every check of a converter (or of all) passed; None without checks."""
    rows = [r for c, rs in compliance.items() if converter in (None, c) for r in rs]
    return None if not rows else all(r["pass"] for r in rows)


def _fmt(x) -> str:
    if x is None:
        return "-"
    return f"{x:.4g}"


def _threshold(r: dict) -> str:
    if r.get("min") is not None and r.get("max") is not None:
        return f"{_fmt(r['min'])} .. {_fmt(r['max'])}"
    if r.get("min") is not None:
        return f">= {_fmt(r['min'])}"
    return f"<= {_fmt(r.get('max'))}"


def _value(r: dict) -> str:
    if r.get("value") is None:
        return "none (no slip)" if r["quantity"] == "time_to_first_slip_s" and r["pass"] else "none"
    return _fmt(r["value"])


def table(compliance: dict, markdown: bool = False) -> list[str]:
    """The pass/fail table (converter, check, quantity, value, threshold, margin, result)."""
    head = ("converter", "check", "quantity", "value", "threshold", "margin", "result")
    rows = [(conv, r["name"], r["quantity"], _value(r), _threshold(r), _fmt(r.get("margin")),
             ("PASS" if r["pass"] else "FAIL") + (f" ({r['reason']})" if r.get("reason")
                                                  and not r["pass"] else ""))
            for conv, rs in compliance.items() for r in rs]
    if not rows:
        return []
    if markdown:
        return (["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                + ["| " + " | ".join(row) + " |" for row in rows])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    fmt = lambda row: "  ".join(str(x).ljust(w) for x, w in zip(row, widths)).rstrip()  # noqa: E731
    return [fmt(head)] + [fmt(row) for row in rows]
