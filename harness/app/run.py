"""`cosim run SCENARIO.toml [--out DIR] [--quiet] [--set key=value ...]`.

Writes `results.csv` (streamed while running) and `results.parquet`, `summary.json` and figures
into `--out` (default `results/<scenario-stem>/`). A `[sweep]` runs one case per value into
sub-folders and draws an overlay of all runs.
"""
from __future__ import annotations

import re
import sys
import time
from pathlib import Path

from harness.errors import UserError
from harness.scenario.load import LoadedScenario, ScenarioError, apply_overrides, load, validate


#: converters up to which `cosim run` prints one verdict line each (beyond: the plant summary)
DESCRIBE_EACH = 10


class RunError(UserError):
    """A run that started and failed; the message says where its rows are."""


def add_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario TOML file")
    parser.add_argument("--out", type=Path, default=None,
                        help="result folder (default: results/<scenario-stem>/)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no messages")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario key before validation, value as TOML "
                             "(e.g. --set simulation.stop=0.5 --set converters.vsc1.kp=200)")


def run(args) -> int:
    loaded = load(args.scenario, args.overrides)
    out = args.out if args.out is not None else Path("results") / args.scenario.stem
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
    if loaded.model.sweep is not None:
        run_sweep(loaded, out, quiet=args.quiet, say=say)
    else:
        run_case(loaded, out, quiet=args.quiet, say=say)
    return 0


# ---------------------------------------------------------------------------------------------

class _Progress:
    """tqdm bar in simulated seconds; callable with the current time or `update(dt)`."""

    def __init__(self, start: float, stop: float, label: str):
        from tqdm import tqdm
        self.start = start
        self.bar = tqdm(total=stop - start, unit="s", desc=label, file=sys.stderr, leave=True,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f}/{total:.3f} s "
                                   "[{elapsed}<{remaining}]")

    def __call__(self, t: float) -> None:
        self.bar.n = min(max(t - self.start, 0.0), self.bar.total)
        self.bar.refresh()

    def update(self, dt: float) -> None:
        self.bar.update(dt)

    def close(self) -> None:
        self.bar.close()


def _progress(options, label: str, quiet: bool):
    if quiet or not sys.stderr.isatty():
        return None
    return _Progress(options.start, options.stop, label)


def run_case(loaded: LoadedScenario, out: Path, *, quiet: bool = False, say=print,
             label: str | None = None) -> dict:
    """Compile, check, run, write results, figures and the summary of one case."""
    from harness.analysis.plant import describe_plant
    from harness.analysis.verdicts import describe
    from harness.master.engine import Master
    from harness.results.summary import write_summary
    from harness.results.writer import CsvRecorder
    from harness.scenario.powersystem import compile_scenario
    from harness.scenario.verify import check_system

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    compiled = check_system(loaded, compile_scenario(loaded))
    for note in compiled.notes:
        say(note)
    timings["compile_s"] = time.perf_counter() - t0
    sc = loaded.model
    title = sc.scenario.name or loaded.path.stem
    out.mkdir(parents=True, exist_ok=True)
    recorder = CsvRecorder(out)
    progress = _progress(compiled.system.options, label or title, quiet)
    base = dict(scenario=loaded.path, name=title, description=sc.scenario.description,
                options=compiled.system.options, instances={
                    c.name: {"fmu": c.fmu, "parameters": c.parameters}
                    for c in compiled.system.components})
    t1 = time.perf_counter()
    try:
        master = Master(compiled.system)
        master.run(recorder, progress)
    except (UserError, RuntimeError, OSError) as exc:
        recorder.close()
        timings["run_s"] = time.perf_counter() - t1
        kept = (f"; the {recorder.rows} rows up to t = {recorder.last_time:.6g} s are in "
                f"{recorder.path}") if recorder.rows else f"; no rows were recorded ({out})"
        write_summary(out, status="failed", error=str(exc), **base, timings=timings,
                      rows=recorder.rows, final_values=recorder.final_values)
        raise RunError(f"{loaded.path}: run failed: {exc}{kept}") from exc
    except KeyboardInterrupt:
        recorder.close()
        timings["run_s"] = time.perf_counter() - t1
        write_summary(out, status="interrupted", **base, timings=timings, rows=recorder.rows,
                      final_values=recorder.final_values)
        say(f"interrupted; {recorder.rows} rows kept in {recorder.path}")
        raise
    finally:
        if progress is not None:
            progress.close()
    recorder.close()
    timings["run_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    df, verdict, plant, files, fault = post_process(recorder, compiled, out, title,
                                                    sc.simulation.output.figures)
    timings["post_s"] = time.perf_counter() - t2
    timings["total_s"] = time.perf_counter() - t0
    summary = dict(status="ok", **base, timings=timings, rows=recorder.rows,
                   steps=round((sc.simulation.stop - sc.simulation.start) / sc.simulation.step),
                   final_values=recorder.final_values, plant=plant, verdicts=verdict,
                   files=[p.relative_to(out) for p in [recorder.path, recorder.parquet_path, *files]
                          if p is not None], notes=[*compiled.notes, *master.notes])
    write_summary(out, **summary)
    say(f"{label or title}: {recorder.rows} rows, {timings['run_s']:.2f} s; results in {out}")
    if len(verdict) <= DESCRIBE_EACH:
        for line in describe(verdict):
            say(f"  {line}")
    if plant is not None and len(verdict) > 2:
        for line in describe_plant(plant):
            say(f"  {line}")
    return {"df": df, "compiled": compiled, "summary": summary, "fault": fault}


def post_process(recorder, compiled, out: Path, title: str, which: str = "worst"):
    """Read the results back, judge them, draw the figures: (df, verdicts, plant summary,
    figure files, fault window). The analysis judges; `results` only draws what it is given."""
    import pandas as pd

    from harness.analysis.plant import plant_summary, ranked
    from harness.analysis.verdicts import assess
    from harness.results.figures import figures

    df = (pd.read_parquet(recorder.parquet_path) if recorder.parquet_path is not None
          else pd.read_csv(recorder.path))
    power = compiled.power
    fault = None
    if power is not None and power.grid.fault is not None:
        fault = (power.grid.fault.start, power.grid.fault.clear)
    verdict, plant, ranking = {}, None, list(compiled.converters)
    if power is not None:
        verdict = assess(df, power, list(compiled.converters))
        plant = plant_summary(verdict, power)
        ranking = ranked(verdict)
    f_grid = (power.f_nom + power.grid.freq_offset_hz) if power is not None else 50.0
    files = figures(df, compiled.converters, out / "figures", title, fault, which=which,
                    ranking=ranking, f_grid=f_grid)
    return df, verdict, plant, files, fault


# ---------------------------------------------------------------------------------------------

def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", text).strip("_") or "case"


def run_sweep(loaded: LoadedScenario, out: Path, *, quiet: bool = False, say=print) -> list[dict]:
    """One case per value of `[sweep]` in `out/NN_label/`, then the overlay figure(s)."""
    from harness.results.figures import sweep_figure
    from harness.results.summary import write_summary

    sweep = loaded.model.sweep
    base = {k: v for k, v in loaded.raw.items() if k != "sweep"}
    leaf = sweep.parameter.rsplit(".", 1)[-1]
    cases = []
    for i, value in enumerate(sweep.values):
        label = sweep.labels[i] if sweep.labels else f"{leaf}={value}"
        try:
            raw = apply_overrides(base, [(sweep.parameter, value)])
            model = validate(raw, loaded.path, loaded.text)
        except ScenarioError as exc:
            raise ScenarioError(f"sweep value {i} ({sweep.parameter} = {value!r}): {exc}") from None
        cases.append((label, LoadedScenario(loaded.path, loaded.text, raw, model)))
    results = []
    for i, (label, case) in enumerate(cases):
        results.append((label, run_case(case, out / f"{i:02d}_{_slug(label)}", quiet=quiet,
                                        say=say, label=label)))
    first = results[0][1]
    overlays = []
    for name in first["compiled"].converters:
        overlays.append(sweep_figure([(label, r["df"]) for label, r in results], name,
                                     out / f"sweep_{name}.png",
                                     f"{loaded.model.scenario.name or loaded.path.stem}: "
                                     f"{sweep.parameter}", first["fault"]))
    write_summary(out, status="ok", scenario=loaded.path, sweep=sweep.model_dump(),
                  cases=[{"label": label, "folder": f"{i:02d}_{_slug(label)}",
                          "verdicts": r["summary"]["verdicts"],
                          "final_values": r["summary"]["final_values"]}
                         for i, (label, r) in enumerate(results)],
                  files=[p.relative_to(out) for p in overlays])
    say(f"sweep of {len(results)} cases; overlay in {out}")
    return results
