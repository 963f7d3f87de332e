"""A campaign's cases: the `[campaign]` grid axes and random parameters of a scenario, expanded,
applied as overrides to the scenario and each result validated before anything runs.

Cases are the Cartesian product of the grid axes (first axis slowest), each combined with every
random sample (`grid x samples`). Sample i draws every random parameter once, from a generator
seeded per parameter, so the same seed gives the same cases whatever the grid. A case's identity
is a hash of its resolved scenario (the validated scenario after the overrides, without the
campaign) and of the contents of the FMUs it loads (`harness.scenario.fingerprint`), so
`--resume` finds a finished case again even when the axes are reordered, and runs it again when
an FMU changed under the same name.
"""
from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from harness.scenario.fingerprint import fmu_fingerprint
from harness.scenario.load import LoadedScenario, ScenarioError, apply_overrides, validate, where
from harness.scenario.schema import Campaign, CampaignRandom

#: hex digits of the sha256 kept as the case id: 48 bits, no collision in any campaign that fits
#: on a disk (birthday bound ~1.7e7 cases for a one-in-a-million chance)
ID_DIGITS = 12


@dataclass(frozen=True)
class Case:
    """One scenario of a campaign: `values` are the overrides by key path (campaign order)."""
    id: str
    index: int
    values: dict[str, Any]
    scenario: LoadedScenario
    labels: dict[str, str] = field(default_factory=dict)
    sample: int | None = None                    # index of the random sample, if any

    @property
    def title(self) -> str:
        return ", ".join(f"{k} = {self.labels.get(k, v)}" for k, v in self.values.items())


def case_id(raw_model: dict, fmus: str = "") -> str:
    """The id of a resolved scenario (`raw_model`) run with FMUs of fingerprint `fmus`."""
    text = json.dumps(raw_model, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256((text + "\0" + fmus).encode()).hexdigest()[:ID_DIGITS]


def scenario_case(loaded: LoadedScenario, values: dict[str, Any], index: int = 0,
                  labels: dict[str, str] | None = None, sample: int | None = None,
                  context: str = "") -> Case:
    """The case of `loaded` (its campaign removed) with the overrides `values` applied, validated.

    Also the entry point for searches that make new cases while a campaign runs."""
    base = {k: v for k, v in loaded.raw.items() if k not in ("campaign", "sweep")}
    try:
        raw = apply_overrides(base, list(values.items()))
        model = validate(raw, loaded.path, loaded.text)
    except ScenarioError as exc:
        shown = ", ".join(f"{k} = {v!r}" for k, v in values.items())
        raise ScenarioError(f"{context or 'campaign case'} ({shown}): {exc}") from None
    resolved = LoadedScenario(loaded.path, loaded.text, raw, model)
    identity = case_id(model.model_dump(mode="json", by_alias=True, exclude={"campaign", "sweep"}),
                       fmu_fingerprint(resolved))
    return Case(identity, index, dict(values), resolved, dict(labels or {}), sample)


def draw(spec: CampaignRandom) -> list:
    """The `samples` values of one random parameter (reproducible from its seed)."""
    rng = np.random.default_rng(spec.seed)
    if spec.distribution == "uniform":
        values = rng.uniform(spec.low, spec.high, spec.samples)
    elif spec.distribution == "normal":
        values = rng.normal(spec.mean, spec.std, spec.samples)
        if spec.low is not None or spec.high is not None:
            values = np.clip(values, spec.low, spec.high)
    else:
        picks = rng.integers(0, len(spec.values), spec.samples)
        return [spec.values[int(i)] for i in picks]
    return [float(v) for v in values]


def parameters(campaign: Campaign) -> list[str]:
    """The campaign's parameters by key path: grid axes, then random parameters."""
    return [a.parameter for a in campaign.grid] + [r.parameter for r in campaign.random]


def expand(loaded: LoadedScenario) -> list[Case]:
    """Every case of the scenario's `[campaign]`, each validated. Two grid points giving the same
    scenario are an error; random samples may repeat one (a `choice`), and then share its run."""
    campaign = loaded.model.campaign
    if campaign is None:
        raise ScenarioError(f"{loaded.path}: no [campaign] table")
    axes = campaign.grid
    draws = [draw(r) for r in campaign.random]
    n_samples = campaign.random[0].samples if campaign.random else 0
    cases: list[Case] = []
    seen: dict[str, tuple[int, tuple]] = {}
    grid_points = itertools.product(*[range(len(a.values)) for a in axes]) if axes else [()]
    for point in grid_points:
        values = {a.parameter: a.values[i] for a, i in zip(axes, point)}
        labels = {a.parameter: a.labels[i] for a, i in zip(axes, point) if a.labels}
        for sample in (range(n_samples) if draws else [None]):
            vals = dict(values)
            if sample is not None:
                vals.update({r.parameter: d[sample] for r, d in zip(campaign.random, draws)})
            index = len(cases)
            context = f"{where(loaded, 'campaign')}: campaign case {index}"
            case = scenario_case(loaded, vals, index, labels, sample, context)
            if case.id in seen and seen[case.id][1] != point:
                raise ScenarioError(f"{where(loaded, 'campaign')}: campaign cases {seen[case.id][0]} "
                                    f"and {index} are the same scenario ({case.title}); "
                                    "an axis repeats a value or sets a key that changes nothing")
            seen.setdefault(case.id, (index, point))
            cases.append(case)
    return cases
