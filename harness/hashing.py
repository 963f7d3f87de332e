"""sha256 digests of a file and of a tree of files: what keys the caches and identities that
must change when a file does (the FMU manifest's source hash, on-demand network exports, a
campaign case's FMUs, an SSP archive's resources). Ground floor: imports nothing of harness."""
from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Iterable


def file_sha256(path: Path) -> str:
    """The hex sha256 of a file's contents, read in 1 MB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def tree_sha256(root: Path, files: Iterable[Path]) -> str:
    """The hex sha256 over `files` in the order given, each as its path relative to `root`
    (POSIX form) and its contents, both NUL-terminated: a rename changes it as an edit does."""
    digest = hashlib.sha256()
    for path in files:
        digest.update(Path(path).relative_to(root).as_posix().encode() + b"\0")
        digest.update(Path(path).read_bytes() + b"\0")
    return digest.hexdigest()
