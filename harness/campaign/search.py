"""Critical values by bisection: pure logic, no Dask, no FMU.

A `Bisection` is a search state over one parameter in `[low, high]`: it proposes the values to
run next (`pending`), takes each run's outcome (`record`: `stable`, `unstable` or `failed`) and
ends with a status:

- `found`: a stable and an unstable value at most `tolerance` apart (`critical_low`,
  `critical_high`, `critical` = their midpoint; `stable_side` says on which side stability lies);
- `stable_at_both_bounds` / `unstable_at_both_bounds`: the bounds and every scan point agree, so
  there is no boundary in the range that the scan can see;
- `not_monotonic`: along the bounds and `scan` evenly spaced interior points the outcome changes
  more than once (or both bounds agree while an interior point differs). Bisection assumes one
  change; this is the only place where more than one can be seen, so a stable or unstable pocket
  narrower than the scan spacing `(high - low) / (scan + 1)` goes unnoticed;
- `failed`: a run failed (an FMU error, a numerically unstable run, a timeout, a criterion column
  without a value); the value and the reason are kept, and the outcome is never taken for the
  criterion.

The first batch (both bounds and the scan points) is independent, so all of it is proposed at
once; bisection then proposes one value at a time. Runs: `2 + scan` for the first batch, plus
`ceil(log2(w / tolerance))` steps where `w = (high - low) / (scan + 1)` is the bracket the scan
left (none when a bound status ends it). With `scan = 3` that is 2 runs more than plain
bisection would spend to the same tolerance, in exchange for seeing non-monotonic outcomes.

`judge(row, stable_when)` turns a `cases` row into an outcome; `SearchGroup` runs the searches of
one grid point (one per converter, or one on the worst converter) on shared runs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

STABLE, UNSTABLE, FAILED_RUN = "stable", "unstable", "failed"
FOUND = "found"
STABLE_AT_BOTH_BOUNDS = "stable_at_both_bounds"
UNSTABLE_AT_BOTH_BOUNDS = "unstable_at_both_bounds"
NOT_MONOTONIC = "not_monotonic"
FAILED = "failed"
STATUSES = (FOUND, STABLE_AT_BOTH_BOUNDS, UNSTABLE_AT_BOTH_BOUNDS, NOT_MONOTONIC, FAILED)
#: interior points of the first batch (see the module doc)
DEFAULT_SCAN = 3
#: relative slack on the tolerance: a bracket of exactly `tolerance` in binary floating point
#: must count as reached
_REL_EPS = 1e-9


def step_count(low: float, high: float, tolerance: float, scan: int = DEFAULT_SCAN) -> int:
    """Most runs one search spends: the first batch plus the bisection steps."""
    width = (high - low) / (scan + 1)
    steps = 0 if width <= tolerance * (1 + _REL_EPS) else math.ceil(
        math.log2(width / tolerance) - _REL_EPS)
    return 2 + scan + steps


@dataclass
class Bisection:
    low: float
    high: float
    tolerance: float
    scan: int = DEFAULT_SCAN
    outcomes: dict[float, str] = field(default_factory=dict)
    reasons: dict[float, str] = field(default_factory=dict)
    status: str | None = None
    reason: str = ""
    stable_side: str | None = None               # "low" or "high": where the stable values lie
    bracket: tuple[float, float] | None = None   # (lo, hi) while bisecting and when found
    _asked: list[float] = field(default_factory=list)

    def __post_init__(self):
        if not self.high > self.low:
            raise ValueError(f"high ({self.high}) must be above low ({self.low})")
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be > 0, got {self.tolerance}")
        if self.scan < 0:
            raise ValueError(f"scan must be >= 0, got {self.scan}")
        n = self.scan + 1
        self._asked = [self.low] + [self.low + (self.high - self.low) * i / n
                                    for i in range(1, n)] + [self.high]

    # -- state -----------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.status is not None

    @property
    def runs(self) -> int:
        return len(self.outcomes)

    @property
    def critical_low(self) -> float | None:
        return self.bracket[0] if self.status == FOUND else None

    @property
    def critical_high(self) -> float | None:
        return self.bracket[1] if self.status == FOUND else None

    @property
    def critical(self) -> float | None:
        return 0.5 * (self.bracket[0] + self.bracket[1]) if self.status == FOUND else None

    def pending(self) -> list[float]:
        """Values asked for and not yet recorded (empty when done)."""
        if self.done:
            return []
        return [v for v in self._asked if v not in self.outcomes]

    # -- progress --------------------------------------------------------------------------
    def record(self, value: float, outcome: str, reason: str = "") -> None:
        if outcome not in (STABLE, UNSTABLE, FAILED_RUN):
            raise ValueError(f"outcome must be {STABLE!r}, {UNSTABLE!r} or {FAILED_RUN!r}")
        if self.done or value not in self._asked or value in self.outcomes:
            return                       # a late or duplicate result (e.g. shared runs)
        self.outcomes[value] = outcome
        if reason:
            self.reasons[value] = reason
        if outcome == FAILED_RUN:
            self.status = FAILED
            self.reason = f"run at {value:g} failed" + (f": {reason}" if reason else "")
            return
        if self.pending():
            return
        if self.bracket is None:
            self._after_scan()
        else:
            self._after_step(value, outcome)

    def _after_scan(self) -> None:
        values = sorted(self.outcomes)
        seq = [self.outcomes[v] for v in values]
        changes = [i for i in range(len(seq) - 1) if seq[i] != seq[i + 1]]
        if not changes:
            self.status = STABLE_AT_BOTH_BOUNDS if seq[0] == STABLE else UNSTABLE_AT_BOTH_BOUNDS
            return
        if len(changes) > 1:
            self.status = NOT_MONOTONIC
            self.reason = "outcome changes %d times along %s" % (
                len(changes), ", ".join(f"{v:g} {o}" for v, o in zip(values, seq)))
            return
        i = changes[0]
        self.stable_side = "low" if seq[0] == STABLE else "high"
        self.bracket = (values[i], values[i + 1])
        self._next()

    def _after_step(self, value: float, outcome: str) -> None:
        lo, hi = self.bracket
        low_outcome = STABLE if self.stable_side == "low" else UNSTABLE
        self.bracket = (value, hi) if outcome == low_outcome else (lo, value)
        self._next()

    def _next(self) -> None:
        lo, hi = self.bracket
        if hi - lo <= self.tolerance * (1 + _REL_EPS):
            self.status = FOUND
            return
        self._asked.append(0.5 * (lo + hi))

    def result(self) -> dict:
        return {"status": self.status, "critical_low": self.critical_low,
                "critical_high": self.critical_high, "critical": self.critical,
                "stable_side": self.stable_side, "runs": self.runs, "reason": self.reason}


# ---------------------------------------------------------------------------------------------

def _matches(have: Any, want: Any) -> bool:
    if isinstance(want, list):
        return any(_matches(have, w) for w in want)
    if isinstance(want, bool) or isinstance(have, bool):
        return isinstance(have, bool) and isinstance(want, bool) and have == want
    if isinstance(want, (int, float)) and isinstance(have, (int, float)):
        return float(have) == float(want)
    return have == want


def judge(row: dict, stable_when: dict, status: str = "ok", error: str = "") -> tuple[str, str]:
    """(outcome, reason) of one converter's `cases` row: `failed` for a failed case or a
    criterion column without a value, else `stable` when every `stable_when` column matches
    (a list: any of its values)."""
    if status != "ok":
        return FAILED_RUN, error or f"case {status}"
    for col in stable_when:
        if row.get(col) is None:
            return FAILED_RUN, (f"{row.get('converter', '')}: no value for {col!r} "
                                "(converter not assessed?)").lstrip(": ")
    bad = [f"{col} = {row.get(col)!r}" for col, want in stable_when.items()
           if not _matches(row.get(col), want)]
    return (UNSTABLE, ", ".join(bad)) if bad else (STABLE, "")


WORST = "worst"


@dataclass
class SearchGroup:
    """The searches of one grid point and one `[[campaign.search]]` entry, on shared runs:
    one `Bisection` per converter (`per = "converter"`), or one for all (`per = "worst"`:
    stable only when every converter is; converter `worst`)."""
    converters: list[str]
    low: float
    high: float
    tolerance: float
    stable_when: dict
    per: str = "converter"
    scan: int = DEFAULT_SCAN
    searches: dict[str, Bisection] = field(default_factory=dict)
    runs: set = field(default_factory=set)

    def __post_init__(self):
        keys = [WORST] if self.per == WORST else list(self.converters)
        self.searches = {k: Bisection(self.low, self.high, self.tolerance, self.scan)
                         for k in keys}

    @property
    def done(self) -> bool:
        return all(s.done for s in self.searches.values())

    def pending(self) -> list[float]:
        """Distinct values some search still waits for."""
        seen: list[float] = []
        for s in self.searches.values():
            seen += [v for v in s.pending() if v not in seen]
        return seen

    def record(self, value: float, rows: list[dict], status: str = "ok", error: str = "") -> None:
        """One case at `value`: its per-converter rows (`converter` key) and its status."""
        self.runs.add(value)
        by_name = {r.get("converter"): r for r in rows}
        for key, search in self.searches.items():
            if key == WORST:
                outcomes = [judge(by_name.get(c, {"converter": c}), self.stable_when, status, error)
                            for c in self.converters]
                failed = [r for o, r in outcomes if o == FAILED_RUN]
                unstable = [r for o, r in outcomes if o == UNSTABLE]
                if failed:
                    search.record(value, FAILED_RUN, "; ".join(failed))
                elif unstable:
                    search.record(value, UNSTABLE, "; ".join(unstable))
                else:
                    search.record(value, STABLE)
            else:
                search.record(value, *judge(by_name.get(key, {"converter": key}),
                                            self.stable_when, status, error))
