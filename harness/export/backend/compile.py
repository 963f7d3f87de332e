"""Compile an FMU's C sources into the linux64 shared library with the system C compiler."""
from __future__ import annotations

from pathlib import Path

from harness.cbuild import (INSTALL_HINT, SHARED_FLAGS, CompileError, CompilerNotFound,
                            find_compiler, run_compiler)

__all__ = ["CFLAGS", "CompileError", "CompilerNotFound", "INSTALL_HINT", "compile_shared",
           "find_compiler"]

CFLAGS = SHARED_FLAGS


def compile_shared(build_dir: Path, sources: list[str], output: str,
                   extra_flags: list[str] | tuple[str, ...] = ()) -> str:
    """Compile `sources` (names relative to `build_dir`) to `build_dir/output`.

    Runs inside `build_dir` with relative names so that no absolute path ends up
    in the binary. `extra_flags` come after the defaults (a later -O wins). Returns the
    compiler's warnings (empty when clean).
    """
    return run_compiler(find_compiler() + list(CFLAGS) + list(extra_flags) + ["-o", output]
                        + list(sources) + ["-lm"], build_dir)
