"""The FMU manifest: which committed FMU is built from which Modelica model, and the guard that
a fresh export still reproduces it.

A manifest is a TOML file; paths in it are relative to the manifest's own folder::

    [[fmu]]
    file = "CollectorNetwork_N2.fmu"       # the committed FMU
    model = "GridSync.CollectorNetwork"    # the class to export
    source = "../modelica/GridSync"        # the Modelica package (folder or single file)
    options = { N = 2 }                    # export overrides (`cosim export --set N=2`)
    sources_sha256 = "..."                 # `source_hash(source)` when the FMU was built

`rebuild` re-exports every FMU (in place, refreshing the hashes, or into another folder);
`check` rebuilds into a temporary folder and compares what must be reproducible byte for byte:
`modelDescription.xml` and every file under `sources/` (binaries depend on the compiler).
"""
from __future__ import annotations

import tempfile
import tomllib
import zipfile
from pathlib import Path
from typing import Union

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictFloat, StrictInt, ValidationError

from harness.errors import UserError
from harness.hashing import tree_sha256

REBUILD_COMMAND = "cosim export --manifest {manifest}"

OptionValue = Union[StrictBool, StrictInt, StrictFloat, str, list[Union[StrictBool, StrictInt, StrictFloat]]]


class ManifestError(UserError):
    """A manifest that cannot be read or does not have the documented keys."""


class FmuEntry(BaseModel):
    model_config = ConfigDict(extra="forbid")

    file: str = Field(min_length=1, pattern=r"\.fmu$")
    model: str = Field(min_length=1, pattern=r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
    source: str = Field(min_length=1)
    options: dict[str, OptionValue] = Field(default_factory=dict)
    sources_sha256: str = Field(default="", pattern=r"^([0-9a-f]{64})?$")


class Manifest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    fmu: list[FmuEntry] = Field(min_length=1)


def source_hash(source: Path) -> str:
    """sha256 over the Modelica files of a package folder (or one file): relative path and
    content of every `*.mo` and `package.order`, in sorted order, so renames count too."""
    source = Path(source)
    if source.is_file():
        files = [source]
        root = source.parent
    elif source.is_dir():
        root = source
        files = sorted(p for p in source.rglob("*")
                       if p.is_file() and (p.suffix == ".mo" or p.name == "package.order"))
    else:
        raise ManifestError(f"{source}: Modelica source not found (expected a package folder or a .mo file)")
    return tree_sha256(root, files)


def load(manifest_path: Path) -> Manifest:
    """Parse and validate a manifest; `ManifestError` names the file and the key."""
    manifest_path = Path(manifest_path)
    try:
        data = tomllib.loads(manifest_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ManifestError(f"{manifest_path}: manifest not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ManifestError(f"{manifest_path}: not valid TOML: {exc}") from None
    try:
        manifest = Manifest.model_validate(data)
    except ValidationError as exc:
        problems = []
        for err in exc.errors():
            key = _key(err["loc"])
            problems.append(f"{manifest_path}: {key}: {err['msg']}"
                            + (f" (got {err['input']!r})" if err["type"] != "missing" else ""))
        raise ManifestError("\n".join(problems)) from None
    seen: dict[str, int] = {}
    for n, entry in enumerate(manifest.fmu):
        if entry.file in seen:
            raise ManifestError(f"{manifest_path}: fmu[{n}].file: {entry.file!r} is already the file of "
                                f"fmu[{seen[entry.file]}]")
        seen[entry.file] = n
    return manifest


def _key(loc: tuple) -> str:
    key = ""
    for part in loc:
        key += f"[{part}]" if isinstance(part, int) else (f".{part}" if key else str(part))
    return key


def _export(manifest_path: Path, n: int, entry: FmuEntry, out: Path) -> Path:
    from harness.export.pipeline import export  # the exporter is only needed when rebuilding

    source = (manifest_path.parent / entry.source).resolve()
    if not source.exists():
        raise ManifestError(f"{manifest_path}: fmu[{n}].source: {entry.source!r} does not exist "
                            f"(relative to the manifest's folder)")
    try:
        overrides = {name: _modelica(value) for name, value in entry.options.items()}
        return Path(export(source, entry.model, out=out, overrides=overrides or None))
    except UserError as exc:
        raise type(exc)(f"{manifest_path}: fmu[{n}] ({entry.file}, {entry.model}): {exc}") from exc


def rebuild(manifest_path: Path, out_dir: Path | None = None) -> list[Path]:
    """Re-export every FMU of the manifest into `out_dir`, or in place next to the manifest
    (then the recorded source hashes are refreshed). Returns the written FMU paths."""
    manifest_path = Path(manifest_path)
    manifest = load(manifest_path)
    target = manifest_path.parent if out_dir is None else Path(out_dir)
    target.mkdir(parents=True, exist_ok=True)
    written = []
    try:
        for n, entry in enumerate(manifest.fmu):
            out = target / entry.file
            out.parent.mkdir(parents=True, exist_ok=True)
            written.append(_export(manifest_path, n, entry, out))
            if out_dir is None:
                entry.sources_sha256 = source_hash((manifest_path.parent / entry.source).resolve())
    finally:
        if out_dir is None and written:
            _write(manifest_path, manifest)    # the hashes of the FMUs rebuilt so far
    return written


def check(manifest_path: Path) -> list[str]:
    """Problems that keep the committed FMUs from being what their sources build; [] if none.
    Each problem names the FMU and the command that fixes it."""
    manifest_path = Path(manifest_path)
    manifest = load(manifest_path)
    fix = REBUILD_COMMAND.format(manifest=manifest_path.as_posix())
    problems = []
    with tempfile.TemporaryDirectory(prefix="cosim-manifest-") as tmp:
        fresh_paths = rebuild(manifest_path, Path(tmp))
        for entry, fresh in zip(manifest.fmu, fresh_paths):
            committed = manifest_path.parent / entry.file
            name = (manifest_path.parent / entry.file).as_posix()
            if not committed.is_file():
                problems.append(f"{name}: missing; build it with `{fix}`")
                continue
            expected = source_hash((manifest_path.parent / entry.source).resolve())
            if entry.sources_sha256 != expected:
                problems.append(f"{name}: recorded sources_sha256 {entry.sources_sha256 or '(none)'} is not "
                                f"the hash of {entry.source} ({expected}): the Modelica sources changed "
                                f"since the FMU was built; rebuild with `{fix}`")
            for member in _differences(committed, fresh):
                problems.append(f"{name}: {member}; rebuild with `{fix}`")
    return problems


def _reproducible(fmu: Path) -> dict[str, bytes]:
    try:
        with zipfile.ZipFile(fmu) as z:
            return {n: z.read(n) for n in z.namelist()
                    if n == "modelDescription.xml" or (n.startswith("sources/") and not n.endswith("/"))}
    except zipfile.BadZipFile:
        raise ManifestError(f"{fmu}: not a zip archive (an FMU is a zip file)") from None


def _differences(committed: Path, fresh: Path) -> list[str]:
    old, new = _reproducible(committed), _reproducible(fresh)
    out = []
    for member in sorted(old.keys() | new.keys()):
        if member not in old:
            out.append(f"{member} is missing from the committed FMU")
        elif member not in new:
            out.append(f"{member} is in the committed FMU but not in a fresh export")
        elif old[member] != new[member]:
            out.append(f"{member} differs from a fresh export")
    return out


def _write(manifest_path: Path, manifest: Manifest) -> None:
    """Rewrite the manifest, keeping the comment lines at its top."""
    header = []
    for line in manifest_path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#") or not line.strip():
            header.append(line)
        else:
            break
    lines = header[:]
    while lines and not lines[-1].strip():
        lines.pop()
    for entry in manifest.fmu:
        lines += ["", "[[fmu]]",
                  f"file = {_toml(entry.file)}",
                  f"model = {_toml(entry.model)}",
                  f"source = {_toml(entry.source)}"]
        if entry.options:
            lines.append("options = { " + ", ".join(f"{_toml_key(k)} = {_toml(v)}"
                                                   for k, v in entry.options.items()) + " }")
        lines.append(f"sources_sha256 = {_toml(entry.sources_sha256)}")
    manifest_path.write_text("\n".join(lines).lstrip("\n") + "\n", encoding="utf-8")


def _modelica(value) -> str:
    """An option value as the Modelica literal `cosim export --set NAME=VALUE` takes."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "{" + ", ".join(_modelica(v) for v in value) + "}"
    return repr(value) if isinstance(value, (int, float)) else value


def _toml_key(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() else _toml(key)


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'
