"""Study campaigns: a scenario's `[campaign]` expanded into validated cases, run on Dask, one
row per case and converter in `DIR/cases.parquet`/`.csv`, stability maps and a report.

The API the searches build on (`harness.campaign`):
- `expand(loaded) -> list[Case]`, `scenario_case(loaded, {key: value}) -> Case`;
- `CampaignRunner(out, workers=, scheduler=, keep=, case_timeout=)`: a context manager;
  `submit(case) -> Future` (one Dask task per case), `completed()` yields `(case, record)` as
  cases finish (cases submitted meanwhile included), `run(cases) -> {case id: record}`;
- a record: `{"case", "status": "ok"|"failed", "error", "run_s", "sim_s", "converters":
  [{"converter", "fault_verdict", "post_fault_verdict", "slips", ..., "equilibrium_exists"}]}`;
- `table.frame(cases, records, parameters)`: the cases table.
"""
from harness.campaign.definition import Case, expand, parameters, scenario_case
from harness.campaign.runner import CampaignRunner, load_records

__all__ = ["Case", "CampaignRunner", "expand", "load_records", "parameters", "scenario_case"]
