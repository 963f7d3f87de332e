"""Synchronization verdicts per converter from a run's results (co-simulation or reference).

For each converter and window (`fault`: inception to clearance, `post_fault`: clearance to the
end; `run` when the scenario has no fault) the verdict is one of

- `synchronized`: at the end of the window the PLL frequency is locked to the grid's and the
  PLL's own input (u_q, minus the FFC compensation when it is on) is close to zero;
- `static error`: frequency locked but the PLL input is far from zero (e.g. a frozen PLL: it
  outputs a wrong angle);
- `loss of synchronism`: the PLL is still slipping at the end of the window: a sustained
  frequency deviation of one sign that has run the angle by at least half a cycle (or a full
  cycle in any case) without turning back;
- `resynchronizing`: the PLL slipped in the window, is no longer slipping and is converging at
  its end (`RESYNCHRONIZING`'s criterion below): e.g. an FFC-PLL whose feed-forward switched on
  late in the fault and is re-locking at clearance. Not a loss of synchronism;
- `not converged`: none of these (still oscillating, or the window is too short to tell);
- `numerically unstable`: the PLL frequency deviation exceeded what the communication step can
  resolve (`unresolved_frequency`); the run's trajectories from then on say nothing about the
  physics, so no other verdict is given for the windows that reach that time.

Slips are counted from the unwrapped PLL angle relative to the grid source angle (its phase jump
and frequency offset included), so a PLL that slips and then locks at a new angle is counted.

An EMT run (three-phase columns, `harness.powersystem.signals.domain_of`) is judged from the
same monitors, lock and alignment on their one-cycle means (an unbalanced voltage's 100 Hz
ripple through an SRF-PLL is no lost lock; README, *EMT runs*), and each converter gets its
fundamental terminal voltage and current per window (`sequences`, `electrical.py`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from harness.analysis.electrical import converter_sequences
from harness.errors import UserError
from harness.powersystem import PowerSystem
from harness.analysis.coherency import window_groups
from harness.analysis.ffc_window import estimation_start, window_offsets
from harness.powersystem.coupled import group_offset
from harness.powersystem.fundamental import cycle_mean
from harness.powersystem.operating import fault_zg, offset_terms
from harness.powersystem.signals import EMT, domain_of

SYNCHRONIZED = "synchronized"
LOSS_OF_SYNCHRONISM = "loss of synchronism"
STATIC_ERROR = "static error"
NOT_CONVERGED = "not converged"
NUMERICALLY_UNSTABLE = "numerically unstable"
#: not locked yet at the end of the window, but it slipped (>= 1 cycle), its frequency is back
#: inside the lock band at the last row, |f_pll - f_grid| over the last half of the tail peaks
#: lower than over its first half (converging), with a mean below `F_SUSTAINED_HZ` there, and
#: the angle moved less than a cycle over the tail (no longer slipping)
RESYNCHRONIZING = "resynchronizing"


@dataclass(frozen=True)
class VerdictKind:
    """A verdict as every consumer shows it: its name, a short label for tables, a map color."""
    name: str
    short: str
    color: str


#: Every verdict, best first: the position is the severity (`severity`), the order in which the
#: plant summary ranks converters, the maps combine samples and converters (the worst wins) and
#: the reports count. The one list: a new verdict is one more line here, at its severity, and
#: every consumer (plant summary, maps, campaign and run reports, compliance) takes it from here.
#: `numerically unstable` is the worst: its trajectories say nothing about the physics, so a cell
#: or a plant holding one must be rerun before any other verdict of it is read.
VERDICTS = (
    VerdictKind(SYNCHRONIZED, "sync", "#4caf50"),
    VerdictKind(RESYNCHRONIZING, "resync", "#aed581"),
    VerdictKind(STATIC_ERROR, "static", "#ffd54f"),
    VerdictKind(NOT_CONVERGED, "n.c.", "#ff9800"),
    VerdictKind(LOSS_OF_SYNCHRONISM, "LOS", "#d32f2f"),
    VerdictKind(NUMERICALLY_UNSTABLE, "unstable", "#7b1fa2"),
)
#: the verdict names, best first
NAMES = tuple(v.name for v in VERDICTS)
KINDS = {v.name: v for v in VERDICTS}


def severity(verdict: str | None) -> int:
    """0 for `synchronized` up to len(VERDICTS) - 1 for the worst verdict; a name that is not a
    verdict (None, a failed run, a table from elsewhere) ranks beyond all of them."""
    try:
        return NAMES.index(verdict)
    except ValueError:
        return len(NAMES)

#: s, length of the end part of a window over which lock is judged (at most half the window):
#: long against the sample time and against one period of the slowest locked PLL oscillation
#: expected here (PLL on 0.05 p.u. residual voltage: natural frequency ~1.8 Hz -> 0.55 s would be
#: a full period; 0.1 s still sees the envelope of its decay without swallowing most of the fault)
TAIL_S = 0.1
#: Hz, |f_pll - f_grid| below which the PLL is locked: a locked PLL's residual ringing after an
#: FFC reset or a clearance is a few tenths of a Hz, a slipping one deviates by several Hz
#: (a slip rate of 1 Hz is one cycle per second, far from any steady state)
F_LOCK_HZ = 1.0
#: Hz, mean deviation of one sign at the end of a window that counts as a sustained frequency
#: deviation: the variable-structure PLL without equilibrium keeps slipping at a bounded
#: 1..4 Hz on the paper's Case A, which this must catch
F_SUSTAINED_HZ = 1.0
#: rad, angle the PLL must have run in one direction (since its frequency deviation last changed
#: sign) for a sustained deviation to count as slipping: half a cycle. Ringing about a stable
#: point turns back well before (a 3 Hz, 4 Hz ringing swings 1.5 rad), a slip does not
SLIP_RUN_RAD = math.pi
#: rad, change of the relative angle over the tail allowed for a locked PLL: less than a quarter
#: cycle; a PLL slipping at F_LOCK_HZ for TAIL_S would move 0.63 rad, so this does not mask slips
ANGLE_LOCK_RAD = math.pi / 2
#: p.u., |PLL input| at the end of the window below which the PLL is aligned: the issue's static
#: error criterion for the frozen PLL (|u_q| > 0.05) and well above the PI loop's residual
UQ_ALIGNED = 0.05
#: rows a window needs before a verdict is attempted: a tail needs a first and a last row and
#: one between them to tell a trend from a single jump
MIN_ROWS = 3
#: cycles the PLL may slip between two recorded rows for the recorded angle to be unwrapped;
#: beyond a quarter cycle per row np.unwrap may fold a slip back, so the angle is integrated
#: from f_pll instead
MAX_UNWRAP_CYCLES_PER_ROW = 0.25


class ResultsError(UserError):
    """The results do not contain what the analysis needs."""


def _json(x):
    if x is None:
        return None
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    x = float(x)
    return None if not math.isfinite(x) else x


def _column(results: pd.DataFrame, name: str, var: str, required: bool = True):
    col = f"{name}.{var}"
    if col in results.columns:
        return results[col].to_numpy(dtype=float)
    if required:
        have = sorted(c for c in results.columns if c.startswith(f"{name}."))
        raise ResultsError(f"results: no column {col!r}; columns of {name!r}: {have or 'none'}")
    return None


def grid_angle(system: PowerSystem, t: np.ndarray) -> np.ndarray:
    """Angle of the grid source E in the common frame (phase jump during the fault, offset)."""
    g = system.grid
    ang = 2 * math.pi * g.freq_offset_hz * t
    if g.fault is not None and g.fault.phase_jump:
        ang = ang + np.where((t >= g.fault.start) & (t < g.fault.clear), g.fault.phase_jump, 0.0)
    return ang


def windows(system: PowerSystem, t: np.ndarray) -> dict[str, tuple[float, float]]:
    """Named [start, end) time windows of the analysis."""
    t_end = float(t[-1]) + 1e-12
    f = system.grid.fault
    if f is None or f.start > t[-1]:
        return {"run": (float(t[0]), t_end)}
    out = {"fault": (f.start, min(f.clear, t_end))}
    if f.clear <= t[-1]:
        out["post_fault"] = (f.clear, t_end)
    return out


@np.errstate(invalid="ignore", divide="ignore", over="ignore")
def classify(t: np.ndarray, rel_angle: np.ndarray, f_dev: np.ndarray, u_pll: np.ndarray,
             u_q: np.ndarray) -> dict:
    """Verdict and figures of one window from its trajectories (see the module doc)."""
    if len(t) < MIN_ROWS:
        return {"verdict": NOT_CONVERGED, "reason": f"only {len(t)} rows in the window",
                "slips": 0, "peak_freq_dev_hz": None, "resync_time_s": None, "final_u_q": None}
    span = float(t[-1] - t[0])
    # at least the last two rows: a window shorter than two assessment tails still has a tail
    tail = t >= min(t[-1] - min(TAIL_S, 0.5 * span), t[-2])
    over = _tail_text(t, tail, span)
    spread = float(rel_angle.max() - rel_angle.min())
    # a runaway frequency integrates to an angle beyond float range: no count to give
    slips = int(spread // (2 * math.pi)) if math.isfinite(spread) else None
    tail_dev = f_dev[tail]
    tail_angle = rel_angle[tail]
    tail_move = float(tail_angle.max() - tail_angle.min())
    locked = bool(np.max(np.abs(tail_dev)) < F_LOCK_HZ and tail_move < ANGLE_LOCK_RAD)
    # the final run: since the frequency deviation last changed sign
    flips = np.nonzero(np.sign(f_dev) != np.sign(f_dev[-1]))[0]
    run0 = min(int(flips[-1]) + 1, len(t) - 1) if len(flips) else 0   # NaN differs from itself
    run_angle = float(abs(rel_angle[-1] - rel_angle[run0]))
    run_time = float(t[-1] - t[run0])
    resynchronizing = _converging(t, tail, f_dev, tail_move) and slips >= 1
    sustained = bool(run_angle >= 2 * math.pi or (
        run_angle >= SLIP_RUN_RAD and run_time >= min(TAIL_S, 0.5 * span)
        and abs(np.mean(f_dev[run0:])) > F_SUSTAINED_HZ))
    if locked:
        aligned = abs(u_pll[-1]) < UQ_ALIGNED
        verdict = SYNCHRONIZED if aligned else STATIC_ERROR
        reason = (f"frequency within {F_LOCK_HZ} Hz {over}; "
                  f"PLL input {u_pll[-1]:+.4f} p.u. ({'<' if aligned else '>='} {UQ_ALIGNED})")
    elif resynchronizing:
        verdict = RESYNCHRONIZING
        reason = (f"slipped {slips} cycle{'s' if slips != 1 else ''} and is re-locking: "
                  f"|f_pll - f_grid| falls to {abs(f_dev[-1]):.3g} Hz at the end (peak "
                  f"{np.max(np.abs(tail_dev)):.3g} Hz {over}), {tail_move:.3g} rad moved over it")
    elif sustained or tail_move >= 2 * math.pi:
        verdict = LOSS_OF_SYNCHRONISM
        reason = (f"still slipping: frequency deviation {np.mean(f_dev[run0:]):+.3g} Hz on average"
                  f" and {run_angle:.3g} rad run in one direction over the last {run_time:.3g} s")
    else:
        verdict = NOT_CONVERGED
        reason = (f"neither locked nor slipping at the end: |f_pll - f_grid| up to "
                  f"{np.max(np.abs(tail_dev)):.3g} Hz {over}")
    resync = None
    if verdict in (SYNCHRONIZED, STATIC_ERROR, RESYNCHRONIZING):
        outside = np.nonzero(np.abs(f_dev) >= F_LOCK_HZ)[0]
        resync = 0.0 if len(outside) == 0 else float(t[min(outside[-1] + 1, len(t) - 1)] - t[0])
    i_peak = int(np.argmax(np.abs(f_dev)))
    return {"verdict": verdict, "reason": reason, "slips": slips,
            "peak_freq_dev_hz": _json(f_dev[i_peak]), "resync_time_s": _json(resync),
            "final_u_q": _json(u_q[-1]), "final_pll_input": _json(u_pll[-1]),
            "final_freq_dev_hz": _json(f_dev[-1])}


def _converging(t: np.ndarray, tail: np.ndarray, f_dev: np.ndarray, tail_move: float) -> bool:
    """`RESYNCHRONIZING`'s criterion but the slip (see its comment)."""
    tt, ft = t[tail], np.abs(f_dev[tail])
    if len(tt) < 2 * MIN_ROWS or tail_move >= 2 * math.pi or ft[-1] >= F_LOCK_HZ:
        return False
    late = tt >= 0.5 * (tt[0] + tt[-1])
    if late.all() or not late.any():        # a tail without two halves in time
        return False
    return bool(ft[late].max() < ft[~late].max() and np.mean(ft[late]) < F_SUSTAINED_HZ)


def unresolved_frequency(t: np.ndarray, f_dev: np.ndarray, step: float) -> dict | None:
    """The first time |f_pll - f_grid| exceeds 1/(2 step), or None.

    The converter exchanges its terminal voltage and current with the rest of the system once per
    communication step `step`, and its own RK4 substeps are no longer than that. A PLL frame that
    deviates from the grid by |f| advances 2 pi |f| step against it per step; beyond pi (|f| >
    1/(2 step)) consecutive points cannot tell that rotation from one the other way, or from a
    slower one (aliasing, as past the Nyquist frequency): the frequency, the slips and the angle
    are artefacts of the step, not physics. A slipping PLL in these studies deviates by a few Hz
    to a few hundred; 1/(2 step) is 10 kHz at the default 50 us.
    """
    bound = 1.0 / (2.0 * step)
    over = np.flatnonzero(np.abs(f_dev) > bound)
    if not len(over):
        return None
    i = int(over[0])
    # the deviation may have run to inf: the peak is that of the finite values, at least the bound
    peak = float(np.max(np.abs(f_dev[np.isfinite(f_dev)]), initial=bound))
    return {"time_s": float(t[i]), "freq_dev_hz": float(f_dev[i]), "peak_freq_dev_hz": peak,
            "bound_hz": bound,
            "reason": (f"|f_pll - f_grid| = {abs(float(f_dev[i])):.4g} Hz at t = {float(t[i]):.6g} s "
                       f"(peak {peak:.4g} Hz) exceeds 1/(2 step) = {bound:.4g} Hz: the PLL frame "
                       "turns by more than pi per communication step, which the step cannot "
                       "resolve"),
            "advice": (f"rerun with a smaller simulation.step (now {step:g} s) or a smaller "
                       "maxInternalStep of the converter FMU; if that does not help, the "
                       "converter's controller (e.g. its PLL gains) is unstable at this step")}


def _tail_text(t: np.ndarray, tail: np.ndarray, span: float) -> str:
    """'over the last 0.1 s', saying so when the window was too short for a full tail."""
    length = float(t[-1] - t[tail][0])
    text = f"over the last {length:.3g} s"
    if length < TAIL_S * (1 - 1e-9):
        text += (f" (the window is only {span:.3g} s long; {TAIL_S:g} s are judged when there "
                 "are at least twice that)")
    return text


def relative_angle(t: np.ndarray, delta: np.ndarray | None, f_dev: np.ndarray,
                   system: PowerSystem) -> np.ndarray:
    """Unwrapped PLL angle minus the grid angle; from f_pll when delta is not recorded."""
    sparse = len(t) > 1 and float(np.max(np.abs(f_dev[1:]) * np.diff(t))) > MAX_UNWRAP_CYCLES_PER_ROW
    if delta is not None and not sparse:
        return np.unwrap(delta) - grid_angle(system, t)
    # trapezoidal integral of the frequency deviation: the angle relative to the grid source
    # up to a constant (the phase jump's steps do not matter for slip counting within a window)
    inc = np.concatenate([[0.0], 0.5 * (f_dev[1:] + f_dev[:-1]) * np.diff(t)])
    return 2 * math.pi * np.cumsum(inc)


def time_to_first_slip(t: np.ndarray, rel_angle: np.ndarray, t0: float) -> float | None:
    """s from `t0` (fault inception) until the PLL angle relative to the grid has first spanned a
    full cycle (max - min over [t0, t] >= 2*pi, the slip count of `classify` turning 1);
    None when it never does."""
    m = t >= t0
    if not np.any(m):
        return None
    a = rel_angle[m]
    span = np.maximum.accumulate(a) - np.minimum.accumulate(a)
    hit = np.nonzero(span >= 2 * math.pi)[0]
    return None if len(hit) == 0 else float(t[m][hit[0]] - t0)


@np.errstate(invalid="ignore", divide="ignore", over="ignore")
def assess(results: pd.DataFrame, system: PowerSystem, converters: list[str],
           strict: bool = False, step: float | None = None) -> dict:
    """Verdicts per converter and window, plus the FFC estimate against the theory.

    Returns `{name: {"fault": {...}, "post_fault": {...}, "a_theory": ..., "a_hat": ...,
    "a_rel_error": ...}}` (JSON-serializable; see `classify` for a window's keys). The monitors
    are optional in the converter contract: a converter whose results lack `f_pll` or `u_q`
    gets `{"assessed": False, "reason": ...}` (with `strict`, a `ResultsError` instead).
    With the communication `step`, a converter whose frequency the step cannot resolve gets
    `"numerically_unstable"` and the verdict `numerically unstable` in every window that reaches
    that time (see `unresolved_frequency`). Results that turn NaN or infinite (a run that
    failed) are judged up to the first such row, whose time is `"non_finite_from_s"`.
    """
    if "time" not in results.columns:
        raise ResultsError("results: no 'time' column")
    by_name = {c.name: k for k, c in enumerate(system.converters)}
    t = results["time"].to_numpy(dtype=float)
    if len(t) == 0:
        raise ResultsError("results: no rows")
    f_grid = system.f_nom + system.grid.freq_offset_hz
    emt = domain_of(results.columns, system) == EMT
    a_theory = None
    if system.grid.fault is not None:
        a_theory = offset_terms(system, "fault")
    out: dict = {}
    trajectories: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name in converters:
        if name not in by_name:
            raise ResultsError(f"converter {name!r} is not in the power system "
                               f"(converters: {sorted(by_name)})")
        k = by_name[name]
        try:
            f_dev = _column(results, name, "f_pll") - f_grid
            u_q = _column(results, name, "u_q")
        except ResultsError as exc:
            if strict:
                raise
            out[name] = {"assessed": False, "reason": str(exc)}
            continue
        delta = _column(results, name, "delta", required=False)
        a_hat = _column(results, name, "a_hat", required=False)
        ffc_on = _column(results, name, "ffc_on", required=False)
        u_pll = u_q - (a_hat * (ffc_on > 0.5) if a_hat is not None and ffc_on is not None else 0.0)
        unstable = None if step is None else unresolved_frequency(t, f_dev, step)
        # a run that failed may end in NaN or inf: the windows are judged up to the first such row
        n = _finite_rows(t, f_dev, u_pll, u_q)
        if n == 0 and unstable is None:
            out[name] = {"assessed": False, "reason": f"{name}: f_pll or u_q is not finite "
                         f"from the first row (t = {t[0]:g} s)"}
            continue
        entry: dict = {}
        if n < len(t):
            entry["non_finite_from_s"] = float(t[n])
        tn = t[:n]
        if delta is not None and not np.all(np.isfinite(delta[:n])):
            delta = None
        rel = relative_angle(tn, None if delta is None else delta[:n], f_dev[:n], system)
        if n == len(t):                 # coherency reads whole trajectories only
            trajectories[name] = (rel, f_dev)
        f_n, f_judged, u_judged = f_dev[:n], f_dev[:n], u_pll[:n]
        if emt and n:                   # lock judged on one-cycle means (an unbalance's ripple)
            f_judged, u_judged = (_cycle_means(tn, f_judged, system.f_nom),
                                  _cycle_means(tn, u_judged, system.f_nom))
        for wname, (t0, t1) in (windows(system, tn) if n else {}).items():
            m = (tn >= t0) & (tn < t1)
            entry[wname] = classify(tn[m], rel[m], f_judged[m], u_judged[m], u_q[:n][m])
            if emt and np.any(m):
                entry[wname]["peak_freq_dev_hz"] = _json(f_n[m][np.argmax(np.abs(f_n[m]))])
        if unstable is not None:
            entry["numerically_unstable"] = unstable
            for wname, (t0, t1) in windows(system, t).items():
                if t1 > unstable["time_s"]:
                    entry[wname] = {"verdict": NUMERICALLY_UNSTABLE, "reason": unstable["reason"],
                                    "advice": unstable["advice"], "slips": None,
                                    "peak_freq_dev_hz": _json(unstable["peak_freq_dev_hz"]),
                                    "resync_time_s": None, "final_u_q": None}
        if system.grid.fault is not None:     # an unresolved frequency slips no real pole
            entry["time_to_first_slip_s"] = (None if unstable is not None else
                                             time_to_first_slip(tn, rel, system.grid.fault.start))
        if a_theory is not None:
            entry["a_theory"] = _json(a_theory[k])
            entry["equilibrium_exists"] = bool(abs(a_theory[k]) < system.grid.fault.residual)
        if a_hat is not None and ffc_on is not None and a_theory is not None:
            f = system.grid.fault
            on = np.nonzero((ffc_on > 0.5) & (t >= f.start) & (t < f.clear) & np.isfinite(a_hat))[0]
            if len(on):
                est = float(a_hat[on[0]])
                entry["a_hat"] = est
                entry["ffc_on_time_s"] = float(t[on[0]])
                entry["a_rel_error"] = _json(abs(est - a_theory[k]) / abs(a_theory[k])
                                             if a_theory[k] != 0 else None)
                resync = (entry.get("fault") or {}).get("resync_time_s")
                if resync is not None:      # from the FFC switch-on until |f| stays in the band
                    entry["resync_after_ffc_s"] = _json(max(0.0, f.start + resync - t[on[0]]))
        if emt:
            try:
                seq = converter_sequences(results, system, name, EMT)
            except UserError as exc:
                seq = {"assessed": False, "reason": str(exc)}
            if seq is not None:
                entry["sequences"] = seq
        out[name] = entry
    if a_theory is not None:
        _against_window(out, results, system)
    if a_theory is not None and trajectories:
        _against_group(out, system, groups_of(results, system, trajectories))
    return out


def _against_window(out: dict, results: pd.DataFrame, system: PowerSystem) -> None:
    """Each FFC estimate's `a_window`, the offset term of its own estimation window at the run's
    PLL angles (`harness.analysis.ffc_window`), and `a_rel_error_window` against it; left out
    when some converter's `delta` is not recorded."""
    t = results["time"].to_numpy(dtype=float)
    deltas = {}
    for c in system.converters:
        d = _column(results, c.name, "delta", required=False)
        if d is None:
            return
        deltas[c.name] = d
    spans = {}
    for name, entry in out.items():
        t_on = entry.get("ffc_on_time_s") if isinstance(entry, dict) else None
        if t_on is not None:
            t0 = estimation_start(t, deltas[name], t_on)
            if t0 is not None:
                spans[name] = (t0, t_on)
    for name, a in window_offsets(t, deltas, system, spans).items():
        entry = out[name]
        entry["a_window"] = _json(a)
        entry["estimation_window_s"] = [_json(spans[name][0]), _json(spans[name][1])]
        entry["a_rel_error_window"] = _json(abs(entry["a_hat"] - a) / abs(a) if a != 0 else None)


def _finite_rows(t: np.ndarray, *signals) -> int:
    """Rows before the first one where the time or a signal is NaN or inf."""
    ok = np.isfinite(t)
    for x in signals:
        ok = ok & np.isfinite(x)
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if len(bad) else len(t)


def groups_of(results: pd.DataFrame, system: PowerSystem,
              trajectories: dict[str, tuple[np.ndarray, np.ndarray]] | None = None) -> dict:
    """The coherent groups per window (`coherency.window_groups`) of the converters in
    `trajectories` (name -> (relative angle, f_pll - f_grid)); default: every converter of
    `system` whose results have `f_pll`."""
    t = results["time"].to_numpy(dtype=float)
    if trajectories is None:
        f_grid = system.f_nom + system.grid.freq_offset_hz
        trajectories = {}
        for c in system.converters:
            f = _column(results, c.name, "f_pll", required=False)
            if f is not None:
                delta = _column(results, c.name, "delta", required=False)
                trajectories[c.name] = (relative_angle(t, delta, f - f_grid, system), f - f_grid)
    return window_groups(t, windows(system, t), {n: a for n, (a, _) in trajectories.items()},
                         {n: f for n, (_, f) in trajectories.items()})


def _against_group(out: dict, system: PowerSystem, groups: dict) -> None:
    """Each converter's `a_group` (the offset of its coherent group in the fault, `group_offset`;
    its own a_k when it is alone) and `a_rel_error` of its FFC estimate against that; the eq. 12
    comparison of the paper's Table II stays as `a_rel_error_eq12`. Each window gets `group`,
    the index of the converter's group in that window (largest first)."""
    index = {c.name: k for k, c in enumerate(system.converters)}
    currents = [c.i_fault for c in system.converters]
    zg = fault_zg(system)
    for window, found in groups.items():
        for g, group in enumerate(found):
            offset = None
            if window == "fault":
                offset = group_offset(system, currents, zg,
                                      [index[n] for n in group["members"]]).offset
            for name in group["members"]:
                entry = out[name]
                if isinstance(entry.get(window), dict):
                    entry[window]["group"] = g
                if offset is not None:
                    entry["a_group"] = _json(offset)
                    if "a_rel_error" in entry and len(group["members"]) > 1:
                        entry["a_rel_error_eq12"] = entry["a_rel_error"]
                        entry["a_rel_error"] = _json(abs(entry["a_hat"] - offset) / abs(offset)
                                                     if offset != 0 else None)
def _cycle_means(t: np.ndarray, x: np.ndarray, f_nom: float) -> np.ndarray:
    """One-cycle means of x (the samples themselves before the first full cycle)."""
    m = cycle_mean(t, x, f_nom)
    return np.where(np.isnan(m), x, m)


def describe(verdicts: dict) -> list[str]:
    """One line per converter for a terminal: the verdict of each window and the FFC estimate."""
    lines = []
    for name, entry in verdicts.items():
        if not entry.get("assessed", True):
            lines.append(f"{name}: not assessed ({entry.get('reason', '')})")
            continue
        parts = []
        for window, label in (("fault", "during the fault"), ("post_fault", "after clearance"),
                              ("run", "over the run")):
            w = entry.get(window)
            if not w:
                continue
            text = f"{label}: {w['verdict']}"
            details = []
            if w.get("slips"):
                details.append(f"{w['slips']} slip{'s' if w['slips'] != 1 else ''}")
            if w["verdict"] == SYNCHRONIZED and w.get("resync_time_s") is not None:
                details.append(f"locked {w['resync_time_s']:.3f} s into the window")
            if w["verdict"] == RESYNCHRONIZING and w.get("final_freq_dev_hz") is not None:
                details.append(f"{w['final_freq_dev_hz']:+.2f} Hz and falling at the end")
            if w["verdict"] == STATIC_ERROR and w.get("final_u_q") is not None:
                details.append(f"u_q = {w['final_u_q']:+.3f} p.u.")
            if w["verdict"] == NUMERICALLY_UNSTABLE:
                details.append(f"peak {w['peak_freq_dev_hz']:.3g} Hz off the grid")
            parts.append(text + (f" ({', '.join(details)})" if details else ""))
        if entry.get("a_rel_error_eq12") is not None:
            parts.append(f"FFC estimate {entry['a_hat']:+.4f} p.u. vs group offset "
                         f"{entry['a_group']:+.4f} ({100 * entry['a_rel_error']:.1f} %; own eq. 12 "
                         f"term {entry['a_theory']:+.4f}, {100 * entry['a_rel_error_eq12']:.1f} %)")
        elif entry.get("a_rel_error") is not None:
            parts.append(f"FFC estimate {entry['a_hat']:+.4f} p.u. vs theory {entry['a_theory']:+.4f} "
                         f"({100 * entry['a_rel_error']:.1f} %)")
        if entry.get("non_finite_from_s") is not None:
            parts.append(f"judged up to t = {entry['non_finite_from_s']:.6g} s, where its "
                         "results turn NaN or infinite")
        seq = entry.get("sequences") or {}
        fault = seq.get("fault") if isinstance(seq.get("fault"), dict) else None
        if fault and fault.get("u_pos") is not None:
            parts.append(f"terminal voltage in the fault u+ {fault['u_pos']:.3f}, "
                         f"u- {fault['u_neg']:.3f} p.u. (means)")
        lines.append(f"{name}: " + "; ".join(parts))
        if entry.get("numerically_unstable"):
            lines.append(f"  {entry['numerically_unstable']['reason']}; "
                         f"{entry['numerically_unstable']['advice']}")
    return lines
