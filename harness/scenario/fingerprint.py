"""What a scenario's results depend on besides its text: the contents of the FMUs it loads.

`fmu_fingerprint(loaded)` is a sha256 over the FMU files the scenario names (every `fmu` key,
resolved as the compiler resolves it), the reference FMUs it may fall back on (`fmus/`, or
`$GRIDSYNC_FMUS`), and what an on-demand network export is built from (the Modelica sources and
the exporter). A campaign keys its cases by it too, so `--resume` reruns a case whose FMU was
replaced under the same name instead of keeping the old result. A named file is hashed once per
process for each (path, size, modification time); the reference FMUs, sources and exporter once
per process.
"""
from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path
from typing import Any

from harness.hashing import file_sha256
from harness.scenario import reference as ref
from harness.scenario.load import LoadedScenario


@functools.lru_cache(maxsize=None)
def _file_hash(path: str, size: int, mtime_ns: int) -> str:
    return file_sha256(Path(path))


def file_hash(path: Path) -> str:
    """sha256 of a file's contents ("missing" when it cannot be read: the run will say why)."""
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    return _file_hash(str(Path(path).resolve()), st.st_size, st.st_mtime_ns)


def _named_fmus(value: Any) -> list[str]:
    """Every string under a key `fmu`, anywhere in a scenario's model dump."""
    if isinstance(value, dict):
        found = [v for k, v in value.items() if k == "fmu" and isinstance(v, str)]
        return found + [f for v in value.values() for f in _named_fmus(v)]
    if isinstance(value, list):
        return [f for v in value for f in _named_fmus(v)]
    return []


def fmu_fingerprint(loaded: LoadedScenario) -> str:
    named = [loaded.folder / Path(p).expanduser() for p in _named_fmus(loaded.model.model_dump())]
    digest = hashlib.sha256()
    for path in named:
        digest.update(f"{path.name}:{file_hash(path)}\0".encode())
    digest.update(_installation(str(ref.fmu_folder()), str(ref.modelica_folder())).encode())
    return digest.hexdigest()


@functools.lru_cache(maxsize=None)
def _installation(fmu_folder: str, modelica_folder: str) -> str:
    """The reference FMUs, the Modelica sources and the exporter: hashed once per process (a
    campaign expands its cases at its start; a later `--resume` is another process)."""
    from harness.scenario.network_fmu import exporter_hash, sources_hash

    digest = hashlib.sha256()
    for path in sorted(Path(fmu_folder).glob("*.fmu")):
        digest.update(f"{path.name}:{file_hash(path)}\0".encode())
    modelica = Path(modelica_folder)
    digest.update((sources_hash(modelica) if modelica.is_dir() else "no sources").encode())
    digest.update(exporter_hash().encode())
    return digest.hexdigest()
