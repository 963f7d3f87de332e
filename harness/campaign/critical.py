"""`[[campaign.search]]`: critical values by bisection for every grid point of a campaign,
scheduled dynamically on the campaign's Dask runner, written to `DIR/critical.parquet` and
`DIR/critical.csv`.

A search runs over the combinations of the campaign's grid axes and random samples, leaving out
the searched parameter and the keys of its `set` (so a search along a grid axis draws the
boundary across the others). Every bisection step is one case, submitted as soon as the step
before it has finished: searches of different lengths share the workers, and a case that
another search or the grid already ran (same scenario, same case id) is not run again.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

from harness.campaign import table
from harness.campaign.definition import Case, draw, scenario_case
from harness.campaign.search import SearchGroup, step_count
from harness.scenario.load import LoadedScenario, ScenarioError, where

CRITICAL_CSV = "critical.csv"
CRITICAL_PARQUET = "critical.parquet"
RESULT_COLUMNS = ("converter", "parameter", "status", "critical_low", "critical_high", "critical",
                  "runs", "stable_side", "reason")


@dataclass(eq=False)
class SearchTask:
    """One `[[campaign.search]]` entry at one grid point (and sample)."""
    index: int                       # of the entry
    spec: Any                        # harness.scenario.schema.CampaignSearch
    point: dict[str, Any]            # the other campaign parameters and the entry's `set`
    sample: int | None
    group: SearchGroup

    def values(self, value: float) -> dict[str, Any]:
        return {**self.point, self.spec.parameter: value}


def plan(loaded: LoadedScenario, columns: Iterable[str]) -> list[SearchTask]:
    """Every search task of the scenario's campaign; the criterion columns are checked against
    the `cases` columns and both bounds of every task validated as cases before anything runs."""
    campaign = loaded.model.campaign
    converters = [c.name for c in loaded.model.converters]
    known = set(columns)
    tasks: list[SearchTask] = []
    for k, spec in enumerate(campaign.search):
        at = where(loaded, "campaign", "search", k)
        bad = sorted(set(spec.stable_when) - known)
        if bad:
            raise ScenarioError(f"{where(loaded, 'campaign', 'search', k, 'stable_when')}: "
                                f"campaign.search[{k}].stable_when: unknown cases column "
                                f"{', '.join(map(repr, bad))}; columns: {', '.join(sorted(known))}")
        skip = {spec.parameter, *spec.set}
        axes = [a for a in campaign.grid if a.parameter not in skip]
        randoms = [r for r in campaign.random if r.parameter not in skip]
        draws = [draw(r) for r in randoms]
        samples = range(randoms[0].samples) if randoms else [None]
        for point in itertools.product(*[a.values for a in axes]) if axes else [()]:
            for sample in samples:
                values = {a.parameter: v for a, v in zip(axes, point)}
                if sample is not None:
                    values.update({r.parameter: d[sample] for r, d in zip(randoms, draws)})
                values.update(spec.set)
                task = SearchTask(k, spec, values, sample, SearchGroup(
                    converters, spec.low, spec.high, spec.tolerance, dict(spec.stable_when),
                    spec.per, spec.scan))
                for bound in (spec.low, spec.high):
                    scenario_case(loaded, task.values(bound),
                                  context=f"{at}: search {spec.name or k} bound")
                tasks.append(task)
    return tasks


def budget(tasks: list[SearchTask]) -> int:
    """Most runs the tasks can cost (the first batch of a group is shared by its converters)."""
    total = 0
    for t in tasks:
        s = t.spec
        first = 2 + s.scan
        steps = step_count(s.low, s.high, s.tolerance, s.scan) - first
        total += first + steps * len(t.group.searches)
    return total


class Scheduler:
    """Feeds the tasks' pending values to `submit(case)` and their results back, sharing runs by
    case id: `offer(case, record)` for every finished case (searches' or not)."""

    def __init__(self, loaded: LoadedScenario, tasks: list[SearchTask],
                 submit: Callable[[Case], Any], known: dict[str, dict] | None = None):
        self.loaded = loaded
        self.tasks = tasks
        self.submit = submit
        self.records: dict[str, dict] = dict(known or {})
        self.waiting: dict[str, list[tuple[SearchTask, float]]] = {}
        self.in_flight: set[str] = set()
        self.submitted = 0

    def expect(self, ids: Iterable[str]) -> None:
        """Cases submitted by someone else (the grid): wait for them instead of submitting."""
        self.in_flight.update(ids)

    def start(self) -> None:
        for task in self.tasks:
            self._advance(task)

    @property
    def done(self) -> bool:
        return all(t.group.done for t in self.tasks)

    def offer(self, case: Case, record: dict) -> bool:
        """A finished case; True when a search was waiting for it."""
        self.records[case.id] = record
        self.in_flight.discard(case.id)
        waiting = self.waiting.pop(case.id, [])
        for task, value in waiting:
            self._feed(task, value, record)
        for task in {id(t): t for t, _ in waiting}.values():
            self._advance(task)
        return bool(waiting)

    def _feed(self, task: SearchTask, value: float, record: dict) -> None:
        task.group.record(value, record.get("converters") or [], record.get("status", "failed"),
                          record.get("error", ""))

    def _advance(self, task: SearchTask) -> None:
        # a value whose case is known already is fed at once, which may ask for the next one
        while True:
            progressed = False
            for value in task.group.pending():
                case = scenario_case(self.loaded, task.values(value),
                                     context=f"search {task.spec.name or task.index}")
                if case.id in self.records:
                    self._feed(task, value, self.records[case.id])
                    progressed = True
                    break
                queue = self.waiting.setdefault(case.id, [])
                if (task, value) not in queue:
                    queue.append((task, value))
                if case.id not in self.in_flight:
                    self.in_flight.add(case.id)
                    self.submitted += 1
                    self.submit(case)
            if not progressed:
                return


def rows(tasks: list[SearchTask]) -> list[dict]:
    """One row per task and search (converter, or `worst`)."""
    out = []
    for t in tasks:
        for conv, s in t.group.searches.items():
            r = s.result()
            out.append({"search": t.spec.name or f"search {t.index}", **t.point,
                        "sample": t.sample, "converter": conv, "parameter": t.spec.parameter,
                        **{c: r[c] for c in RESULT_COLUMNS if c in r},
                        "group_runs": len(t.group.runs)})
    return out


def frame(tasks: list[SearchTask]):
    import pandas as pd

    data = rows(tasks)
    point_cols: list[str] = []
    for d in data:
        point_cols += [k for k in d if k not in point_cols]
    lead = ["search"]
    tail = [*RESULT_COLUMNS, "group_runs", "sample"]
    params = [c for c in point_cols if c not in lead and c not in tail]
    df = pd.DataFrame(data, columns=[*lead, *params, *tail])
    for p in params:                     # one type per column: numbers, else text
        vals = [v for v in df[p] if v is not None]
        if vals and not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            df[p] = df[p].map(lambda v: None if v is None else str(v))
    for c in ("critical_low", "critical_high", "critical"):
        df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)
    df["runs"] = df["runs"].astype("Int64")
    df["sample"] = df["sample"].astype("Int64")
    return df


def write(df, out: Path) -> list[Path]:
    """critical.csv and (with pyarrow) critical.parquet, each written whole then moved in place."""
    return table.write(df, out, CRITICAL_CSV, CRITICAL_PARQUET)


def describe(df, limit: int = 20) -> list[str]:
    """One line per search row for a terminal (the first `limit`)."""
    lines = []
    skip = {"search", "converter", "parameter", "status", "reason", "group_runs", "sample",
            *RESULT_COLUMNS}
    for _, r in df.head(limit).iterrows():
        at = ", ".join(f"{k} = {r[k]}" for k in df.columns if k not in skip and r[k] is not None
                       and not (isinstance(r[k], float) and r[k] != r[k]))
        head = f"{r['search']}{f' ({at})' if at else ''}, {r['converter']}: {r['parameter']} "
        if r["status"] == "found":
            text = (f"critical {r['critical']:.6g} in [{r['critical_low']:.6g}, "
                    f"{r['critical_high']:.6g}], stable on the {r['stable_side']} side")
        else:
            text = str(r["status"]).replace("_", " ") + (f" ({r['reason']})" if r["reason"] else "")
        lines.append(f"{head}{text}; {r['runs']} runs")
    if len(df) > limit:
        lines.append(f"... and {len(df) - limit} more rows")
    return lines


def report_lines(folder: Path) -> list[str]:
    """The campaign report's section on the searches (none without `critical.csv`)."""
    import pandas as pd

    path = Path(folder) / CRITICAL_CSV
    if not path.exists():
        return []
    df = pd.read_csv(path)
    if df.empty:
        return []
    skip = {"search", "sample", "group_runs", *RESULT_COLUMNS}
    params = [c for c in df.columns if c not in skip]
    lines = ["## Critical values (bisection)", "",
             "One row per search, grid point and converter; `found`: the boundary lies in "
             "[low, high] (stable on the `stable side`); `stable/unstable at both bounds`: the "
             "bounds and the scan points agree; `not_monotonic`: the outcome changes more than "
             "once along them; `failed`: a run failed (never read as the criterion).", "",
             "| search | " + " | ".join(f"`{p}`" for p in params)
             + " | converter | parameter | status | critical | bracket | stable side | runs |",
             "|" + "---|" * (len(params) + 8)]
    for _, r in df.iterrows():
        cells = ["-" if pd.isna(r[p]) else str(r[p]) for p in params]
        found = r["status"] == "found"
        status = str(r["status"]) + (f" ({r['reason']})" if isinstance(r["reason"], str)
                                     and r["reason"] else "")
        lines.append(f"| {r['search']} | " + " | ".join(cells) + f" | {r['converter']} | "
                     f"`{r['parameter']}` | {status.replace('|', '/')} | "
                     + (f"{r['critical']:.6g} | [{r['critical_low']:.6g}, {r['critical_high']:.6g}]"
                        if found else "- | -")
                     + f" | {r['stable_side'] if found else '-'} | {r['runs']} |")
    return lines + [""]
