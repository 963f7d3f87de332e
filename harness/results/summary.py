"""`summary.json`: what ran, with which options, how long it took, where it ended, the verdicts."""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from harness.errors import UserError

SUMMARY = "summary.json"


class SummaryError(UserError):
    """A `summary.json` that is not valid JSON."""


def _plain(x):
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return _plain(dataclasses.asdict(x))
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, Path):
        return x.as_posix()
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if hasattr(x, "item") and callable(x.item):          # numpy scalars
        return _plain(x.item())
    return x


def write_summary(folder: Path, **content) -> Path:
    path = Path(folder) / SUMMARY
    path.write_text(json.dumps(_plain(content), indent=2, sort_keys=False) + "\n", encoding="utf-8")
    return path


def read_summary(folder: Path) -> dict:
    """The `summary.json` of a results folder; {} when there is none."""
    path = Path(folder) / SUMMARY
    if not path.exists():
        return {}
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise SummaryError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
