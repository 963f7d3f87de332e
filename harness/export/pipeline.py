"""`export()`: a Modelica class to an FMI 2.0 co-simulation FMU (front end + back end)."""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from harness.errors import UserError


def default_output(model: str) -> Path:
    """`<ModelName>.fmu` in the current folder (the last part of the class name)."""
    return Path.cwd() / f"{model.rsplit('.', 1)[-1]}.fmu"


def export(source: str | Path, model: str, out: str | Path | None = None,
           overrides: dict[str, str] | None = None, extra_flags: tuple[str, ...] = ()) -> Path:
    """Export class `model` of `source` (a .mo file or package folder) to the FMU `out`
    (`extra_flags`: more C compiler flags for its binary, see `build_fmu`).

    The FMU is written under a temporary name in the target folder and renamed at
    the end, so a failure never leaves a (partial or stale-looking) output file.
    """
    from harness.export.backend import build_fmu
    from harness.export.frontend import load_model

    source = Path(source)
    if not source.exists():
        raise UserError(f"{source}: no such Modelica file or package folder")
    out = Path(out) if out is not None else default_output(model)
    if out.suffix.lower() != ".fmu":
        raise UserError(f"{out}: the output file must end in .fmu")
    if out.is_dir():
        raise UserError(f"{out}: is a folder; give the FMU's file name")
    flat = load_model(source, model, dict(overrides or {}))
    return build_fmu(portable_locations(flat, source), out, extra_flags)


def portable_locations(obj, source: Path):
    """`obj` with the folder that holds `source` dropped from every "file:line" it carries.

    The front end names files as they were given (``modelica/GridSync/VSC.mo`` or an
    absolute path); inside an FMU they become ``GridSync/VSC.mo``, so that the FMU
    does not depend on where the sources were checked out.
    """
    parent = str(Path(source).parent)
    if parent in ("", "."):
        return obj
    prefixes = tuple(p + os.sep for p in dict.fromkeys((parent, str(Path(source).resolve().parent))))

    def fix(text: str) -> str:
        for p in prefixes:
            if text.startswith(p):
                return text[len(p):]
        return text

    return _map_locations(obj, fix)


def _map_locations(obj, fix):
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        changes = {}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            new = fix(value) if f.name in ("source", "message") and isinstance(value, str) \
                else _map_locations(value, fix)
            if new is not value:
                changes[f.name] = new
        return dataclasses.replace(obj, **changes) if changes else obj
    if isinstance(obj, (list, tuple)):
        items = [_map_locations(x, fix) for x in obj]
        if all(a is b for a, b in zip(items, obj)):
            return obj
        return items if isinstance(obj, list) else tuple(items)
    if isinstance(obj, dict):
        out = {k: _map_locations(v, fix) for k, v in obj.items()}
        return obj if all(out[k] is obj[k] for k in obj) else out
    return obj
