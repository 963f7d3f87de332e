"""The compliance checks of a scenario: its `[[compliance]]` entries, or the profile file named by
`compliance = "FILE.toml"` (relative to the scenario), validated before anything runs."""
from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from harness.scenario.load import (LoadedScenario, ScenarioError, _find_line, _key_lines,
                                   read_toml, where)
from harness.scenario.schema import ComplianceCheck, ComplianceProfile


def profile_path(loaded: LoadedScenario) -> Path | None:
    spec = loaded.model.compliance_file
    if spec is None:
        return None
    path = Path(spec)
    return path if path.is_absolute() else loaded.folder / path


def load_profile(path: Path, referenced_at: str = "") -> tuple[ComplianceProfile, str]:
    """The validated profile and its text; errors name the file and line."""
    via = f" (compliance = {str(path)!r} at {referenced_at})" if referenced_at else ""
    text, raw = read_toml(path, "no such compliance profile", "cannot read the compliance profile",
                          via)
    try:
        return ComplianceProfile.model_validate(raw), text
    except ValidationError as exc:
        lines = _key_lines(text)
        problems = []
        for err in exc.errors():
            loc = tuple(err["loc"])
            line = _find_line(loc, lines)
            key = ".".join(str(p) if not isinstance(p, int) else f"[{p}]" for p in loc)
            key = key.replace(".[", "[")
            msg = err["msg"].replace("Value error, ", "").replace("Input should be", "expected")
            if err["type"] == "extra_forbidden":
                msg = "unknown key"
            elif err["type"] not in ("value_error", "missing"):
                msg += f", got {err.get('input')!r}"
            problems.append(f"{path}{f':{line}' if line else ''}: {key or 'profile'}: {msg}")
        raise ScenarioError("\n".join(problems)) from None


def checks(loaded: LoadedScenario) -> list[ComplianceCheck]:
    """The scenario's checks (none: []). A check without `window` needs a `[grid.fault]`."""
    spec = loaded.model.compliance
    if spec is None and loaded.model.compliance_file is None:
        return []
    if spec is None:
        path = profile_path(loaded)
        profile, text = load_profile(path, where(loaded, "compliance"))
        found = profile.compliance
        locate = lambda i: f"{path}:{_find_line(('compliance', i), _key_lines(text)) or ''}"  # noqa: E731
    else:
        found = list(spec)
        locate = lambda i: where(loaded, "compliance", i)          # noqa: E731
    if not loaded.model.converters:
        raise ScenarioError(f"{where(loaded, 'compliance')}: compliance checks judge converters; "
                            "this scenario has no [[converters]]")
    has_fault = loaded.model.grid is not None and loaded.model.grid.fault is not None
    for i, c in enumerate(found):
        if c.window is None and not has_fault:
            raise ScenarioError(f"{locate(i)}: compliance[{i}] ({c.name or c.quantity}): "
                                "no [grid.fault] to measure from; give the check a "
                                "window = [t0, t1] (s)")
    return found
