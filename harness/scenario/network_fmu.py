"""The CollectorNetwork(N) FMU for a topology: the committed one, or an export cached on demand.

N is structural (one FMU per N). For an N without a committed `fmus/CollectorNetwork_N{N}.fmu`
the model is exported from the Modelica sources into `$GRIDSYNC_CACHE` (default
`~/.cache/gridsync`), in a file keyed by the sha256 of the sources and N, so a changed model
is re-exported and an unchanged one is reused.
"""
from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

from harness.cbuild import cache_folder
from harness.errors import UserError
from harness.scenario import reference as ref

MODEL = "GridSync.CollectorNetwork"


class NetworkExportError(UserError):
    """The collector-network FMU for this N cannot be made."""


def sources_hash(folder: Path) -> str:
    """sha256 over the relative names and contents of the `.mo` files of a Modelica package."""
    digest = hashlib.sha256()
    files = sorted(p for p in folder.rglob("*.mo") if p.is_file())
    if not files:
        raise NetworkExportError(f"no Modelica sources (*.mo) under {folder}")
    for p in files:
        digest.update(p.relative_to(folder).as_posix().encode() + b"\0")
        digest.update(p.read_bytes() + b"\0")
    return digest.hexdigest()


def cached_path(n: int, source: Path) -> Path:
    return cache_folder() / f"CollectorNetwork_N{n}-{sources_hash(source)[:16]}.fmu"


def network_fmu_for(n: int, *, export_missing: bool = True,
                    source: Path | None = None) -> tuple[Path, str | None]:
    """(path, note): the committed FMU for N, else the cached/exported one (note says which)."""
    committed = ref.fmu_folder() / f"CollectorNetwork_N{n}.fmu"
    if committed.is_file() or not export_missing:
        return committed, None
    source = source or ref.modelica_folder()
    if not source.is_dir():
        raise NetworkExportError(
            f"no committed {committed.name} for a topology with {n} converters, and no Modelica "
            f"sources at {source} to export one from (set GRIDSYNC_MODELICA)")
    target = cached_path(n, source)
    if target.is_file():
        return target, f"network: cached export {target}"
    return export_network(n, source, target), f"network: exported N = {n} to {target}"


def export_network(n: int, source: Path, target: Path) -> Path:
    if not any(shutil.which(cc) for cc in (os.environ.get("CC") or "cc", "gcc", "clang")):
        raise NetworkExportError(
            f"a topology with {n} converters needs CollectorNetwork_N{n}.fmu, which is exported "
            "on demand, but no C compiler (cc, gcc or clang) is on PATH; install one or commit "
            f"the FMU (cosim export {source} --model {MODEL} --set N={n})")
    from harness.export.pipeline import export

    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(f".{os.getpid()}.part.fmu")
    try:
        produced = export(str(source), MODEL, partial, overrides={"N": str(n)})
        if produced is not None and Path(produced).resolve() != partial.resolve():
            shutil.move(str(produced), partial)
        os.replace(partial, target)             # atomic: a concurrent run never sees half a file
    finally:
        partial.unlink(missing_ok=True)
    return target
