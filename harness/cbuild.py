"""The system C compiler, and small C programs and libraries built once and cached.

Ground floor: the exporter compiles FMU binaries with `find_compiler`; the parts of the harness
that run native code (the master's native loop, out-of-process FMUs, adapters) build their C
sources with `build`, which caches the result under ``$GRIDSYNC_CACHE`` (default
``~/.cache/gridsync``) in ``native/``, keyed by the sha256 of the sources, the flags and the
compiler (its executable's path, size and date), so a changed source or compiler is rebuilt
and an unchanged one is loaded at once.
"""
from __future__ import annotations

import functools
import hashlib
import os
import shlex
import shutil
import subprocess
from pathlib import Path
from typing import Literal

from harness.errors import UserError

CANDIDATES = ("cc", "gcc", "clang")
#: generous: the largest GridSync model compiles in well under a minute
COMPILE_TIMEOUT = 600
INSTALL_HINT = ("install one (Debian/Ubuntu: `sudo apt-get install gcc`; Fedora: `sudo dnf install gcc`; "
                "macOS: `xcode-select --install`) or point $CC at it")
SHARED_FLAGS = ("-O2", "-fPIC", "-shared", "-std=c99", "-Wall", "-fvisibility=hidden")
EXECUTABLE_FLAGS = ("-O2", "-std=c99", "-Wall")


class CompilerNotFound(UserError):
    """No usable C compiler on this machine."""


class CompileError(UserError):
    """The C compiler rejected the sources."""


def cache_folder() -> Path:
    """Where on-demand builds and exports are kept: ``$GRIDSYNC_CACHE`` or ``~/.cache/gridsync``."""
    return Path(os.environ.get("GRIDSYNC_CACHE") or Path.home() / ".cache" / "gridsync")


def find_compiler() -> list[str]:
    """The compiler command: $CC if set, else the first of cc, gcc, clang on PATH."""
    cc = os.environ.get("CC", "").strip()
    if cc:
        argv = shlex.split(cc)
        exe = shutil.which(argv[0])
        if exe is None:
            raise CompilerNotFound(f"the C compiler named by $CC ({cc!r}) was not found; "
                                   f"unset CC to use cc/gcc/clang from PATH, or {INSTALL_HINT}")
        return [exe] + argv[1:]
    for name in CANDIDATES:
        exe = shutil.which(name)
        if exe is not None:
            return [exe]
    raise CompilerNotFound("no C compiler found: $CC is not set and none of cc, gcc, clang is on PATH; "
                           f"native code is compiled on this machine, so {INSTALL_HINT}")


def run_compiler(cmd: list[str], cwd: Path) -> str:
    """Run one compiler command in `cwd`; its warnings (empty when clean)."""
    env = dict(os.environ, LC_ALL="C", SOURCE_DATE_EPOCH="0")
    try:
        proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env, check=False,
                              timeout=COMPILE_TIMEOUT)
    except subprocess.TimeoutExpired as exc:
        raise CompileError(f"C compilation did not finish within {COMPILE_TIMEOUT} s "
                           f"({shlex.join(cmd)})") from exc
    except OSError as exc:
        raise CompilerNotFound(f"the C compiler {cmd[0]} could not be run ({exc}); {INSTALL_HINT}") from exc
    if proc.returncode != 0:
        raise CompileError(f"C compilation failed ({shlex.join(cmd)}):\n{proc.stderr.strip()}")
    return proc.stderr.strip()


@functools.lru_cache(maxsize=None)
def _compiler_identity(compiler: tuple[str, ...]) -> str:
    """What keys a build to the compiler: its executable's real path, size and modification time
    (an upgraded compiler is another file), which costs a stat instead of running
    `cc --version` in every process."""
    exe = shutil.which(compiler[0]) or compiler[0]
    try:
        real = os.path.realpath(exe)
        st = os.stat(real)
    except OSError:
        return exe
    return f"{real}:{st.st_size}:{st.st_mtime_ns}"


def build(name: str, sources: dict[str, str], kind: Literal["shared", "executable"] = "shared",
          flags: tuple[str, ...] = (), libraries: tuple[str, ...] = ("-lm",)) -> Path:
    """Compile `sources` (file name -> C text, headers included) into a cached binary.

    `name` names the product (``native/<name>-<key>.so`` or without suffix for an
    executable). The first ``.c`` files are compiled; headers are only written beside them.
    Raises `CompilerNotFound` when there is no compiler and `CompileError` when it fails;
    a concurrent build of the same key is harmless (the file is replaced atomically).
    """
    compiler = find_compiler()
    base = SHARED_FLAGS if kind == "shared" else EXECUTABLE_FLAGS
    all_flags = list(base) + list(flags)
    digest = hashlib.sha256()
    for part in [kind, *compiler, _compiler_identity(tuple(compiler)), *all_flags, *libraries]:
        digest.update(part.encode() + b"\0")
    for file_name in sorted(sources):
        digest.update(file_name.encode() + b"\0" + sources[file_name].encode() + b"\0")
    suffix = ".so" if kind == "shared" else ""
    target = cache_folder() / "native" / f"{name}-{digest.hexdigest()[:16]}{suffix}"
    if target.is_file():
        return target
    build_dir = target.parent / f".{target.name}.{os.getpid()}.build"
    if build_dir.exists():
        shutil.rmtree(build_dir)
    build_dir.mkdir(parents=True)
    try:
        for file_name, text in sources.items():
            (build_dir / file_name).write_text(text)
        c_files = sorted(f for f in sources if f.endswith(".c"))
        out = "product" + suffix
        run_compiler(compiler + all_flags + ["-o", out] + c_files + list(libraries), build_dir)
        os.replace(build_dir / out, target)
    finally:
        shutil.rmtree(build_dir, ignore_errors=True)
    return target
