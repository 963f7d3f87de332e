"""harness.cbuild: C sources built once, cached by content, with clear errors."""
import ctypes
import subprocess

import pytest

from harness import cbuild

ADD = {"add.c": '__attribute__((visibility("default"))) int add(int a, int b) { return a + b; }\n'}


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GRIDSYNC_CACHE", str(tmp_path))
    return tmp_path


def test_shared_library_built_once_and_loaded(cache):
    path = cbuild.build("add", ADD)
    assert path.parent == cache / "native" and path.suffix == ".so"
    assert ctypes.CDLL(str(path)).add(2, 3) == 5
    mtime = path.stat().st_mtime_ns
    assert cbuild.build("add", ADD) == path and path.stat().st_mtime_ns == mtime
    changed = cbuild.build("add", {"add.c": ADD["add.c"].replace("a + b", "a - b")})
    assert changed != path and ctypes.CDLL(str(changed)).add(2, 3) == -1


def test_executable_with_header():
    sources = {"main.c": '#include "k.h"\n#include <stdio.h>\nint main(void){printf("%d", K);return 0;}\n',
               "k.h": "#define K 42\n"}
    exe = cbuild.build("k", sources, kind="executable")
    assert subprocess.run([str(exe)], capture_output=True, text=True).stdout == "42"


def test_compile_error_names_the_compiler_message():
    with pytest.raises(cbuild.CompileError, match="(?s)C compilation failed.*error"):
        cbuild.build("bad", {"bad.c": "int f( { }\n"})
    assert not list((cbuild.cache_folder() / "native").glob("bad-*"))


def test_no_compiler(monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    with pytest.raises(cbuild.CompilerNotFound, match=r"\$CC"):
        cbuild.build("add", ADD)
    monkeypatch.delenv("CC")
    monkeypatch.setenv("PATH", "")
    with pytest.raises(cbuild.CompilerNotFound, match="none of cc, gcc, clang"):
        cbuild.build("add", ADD)
