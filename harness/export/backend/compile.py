"""Compile an FMU's C sources into the linux64 shared library with the system C compiler."""
from __future__ import annotations

from pathlib import Path

from harness.cbuild import (INSTALL_HINT, SHARED_FLAGS, CompileError, CompilerNotFound,
                            find_compiler, run_compiler)

__all__ = ["CFLAGS", "CompileError", "CompilerNotFound", "INSTALL_HINT", "compile_shared",
           "find_compiler"]

#: -fno-math-errno: the math functions need not set errno (nothing reads it), so the compiler
#: may treat sin(x), cos(x), exp(x) as the pure functions they are and compute each once per
#: evaluation (and sqrt as one instruction). Their values are the same bits either way.
CFLAGS = (*SHARED_FLAGS, "-fno-math-errno")


def compile_shared(build_dir: Path, sources: list[str], output: str,
                   extra_flags: list[str] | tuple[str, ...] = (),
                   units: dict[str, list[list[str]]] | None = None) -> str:
    """Compile `sources` (names relative to `build_dir`) to `build_dir/output`.

    Runs inside `build_dir` with relative names so that no absolute path ends up
    in the binary. `extra_flags` come after the defaults (a later -O wins). Returns the
    compiler's warnings (empty when clean).
    """
    units = {src: u for src, u in (units or {}).items() if len(u) > 1}
    if not units:
        return run_compiler(find_compiler() + list(CFLAGS) + list(extra_flags) + ["-o", output]
                            + list(sources) + ["-lm"], build_dir)
    return _compile_in_units(build_dir, sources, output, list(extra_flags), units)


def _compile_in_units(build_dir: Path, sources: list[str], output: str, extra: list[str],
                      units: dict[str, list[list[str]]]) -> str:
    """Sources split into translation units (`units[source]`: the -D flags of each) are
    compiled to objects two at a time, then linked: a large model's halves in parallel."""
    from concurrent.futures import ThreadPoolExecutor

    cc = find_compiler()
    jobs = []
    for src in sources:
        for k, defines in enumerate(units.get(src, [[]])):
            obj = f"{Path(src).stem}.{k}.o"
            jobs.append((obj, cc + list(CFLAGS) + extra + defines + ["-c", "-o", obj, src]))
    with ThreadPoolExecutor(max_workers=2) as pool:
        warnings = list(pool.map(lambda job: run_compiler(job[1], build_dir), jobs))
    warnings.append(run_compiler(cc + list(CFLAGS) + extra + ["-o", output]
                                 + [obj for obj, _ in jobs] + ["-lm"], build_dir))
    return "\n".join(w for w in warnings if w)
