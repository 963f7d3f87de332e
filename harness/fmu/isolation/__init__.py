"""Out-of-process FMU instances: the isolation shim and its host process (C, built on demand).

An isolated instance looks like any other to the master: `harness.fmu.Instance` loads the shim
library (`shim.c`) in place of the FMU's binary, and the shim exports the FMI 2.0 co-simulation
functions, forwarding the calls over shared memory to a host process (`host.c`) that loads the
real binary. Instances of one binary share a host (exclusive ones: a host each), and the calls
are pipelined: one message per host and communication point (README.md). `protocol.h` is the
layout of the shared region. Both are compiled with `harness.cbuild.build` (cached).
"""
from __future__ import annotations

import ctypes
from ctypes import c_char_p, c_double, c_int, c_uint32, c_void_p, POINTER
from functools import lru_cache
from pathlib import Path

from harness.cbuild import CompilerNotFound, build

HERE = Path(__file__).parent
#: gsiso_state: what ended the host process
ALIVE, SIGNALLED, EXITED, TIMED_OUT = 0, 1, 2, 3


def isolated(built_by_gridsync: bool, own: str | None = None, run_level: str = "auto") -> bool:
    """Whether an instance runs in a host process: the run-level mode unless "auto", else the
    component's own, else "process" for every FMU the GridSync exporter did not build."""
    mode = run_level if run_level != "auto" else own
    if mode is None:
        mode = "none" if built_by_gridsync else "process"
    return mode == "process"


def _sources(*names: str) -> dict[str, str]:
    return {name: (HERE / name).read_text() for name in names}


def _build(name: str, files: tuple[str, ...], **kw) -> Path:
    try:
        return build(name, _sources(*files), **kw)
    except CompilerNotFound as exc:
        raise CompilerNotFound(f"{exc} (FMUs run in their own process through a small C program "
                               "built on first use; or run them in-process with "
                               "isolation = \"none\")") from None


@lru_cache(maxsize=None)
def host_executable() -> Path:
    # no fused multiply-add: a loop iterated in the host rounds as the master's executor does
    return _build("gridsync-fmu-host", ("host.c", "protocol.h", "futex.h"), kind="executable",
                  flags=("-ffp-contract=off", "-fno-fast-math"), libraries=("-ldl", "-lm"))


@lru_cache(maxsize=None)
def shim_library():
    """The shim as an `Fmi2Library` (loaded once; every isolated instance shares it)."""
    from harness.fmu.fmi2 import Fmi2Library

    lib = Fmi2Library(_build("gridsync-fmu-shim", ("shim.c", "protocol.h", "futex.h")))
    dll = lib._dll
    dll.gsiso_configure.restype = c_int
    dll.gsiso_configure.argtypes = [c_char_p, c_char_p, c_char_p, c_double, c_uint32,
                                    POINTER(c_uint32), c_uint32, POINTER(c_uint32), c_char_p, c_int,
                                    c_int, c_char_p]
    dll.gsiso_state.restype = c_int
    dll.gsiso_state.argtypes = [c_void_p, POINTER(c_int)]
    dll.gsiso_failed_state.restype = c_int
    dll.gsiso_failed_state.argtypes = [POINTER(c_int)]
    dll.gsiso_pid.restype = c_int
    dll.gsiso_pid.argtypes = [c_void_p]
    dll.gsiso_set_deadline.restype = None
    dll.gsiso_set_deadline.argtypes = [c_void_p, c_double, c_double]
    dll.gsiso_discard.restype = None
    dll.gsiso_discard.argtypes = [c_void_p]
    dll.gsiso_blame.restype = c_void_p
    dll.gsiso_blame.argtypes = [POINTER(c_char_p), POINTER(c_int), POINTER(c_int),
                                POINTER(c_double), POINTER(c_double)]
    dll.gsiso_messages.restype = ctypes.c_uint64
    dll.gsiso_messages.argtypes = []
    dll.gsiso_host_instances.restype = c_int
    dll.gsiso_host_instances.argtypes = [c_void_p]
    dll.gsiso_profile.restype = None
    dll.gsiso_profile.argtypes = [POINTER(c_double)]
    dll.gsiso_loop_define.restype = c_void_p
    dll.gsiso_loop_define.argtypes = [c_uint32, c_uint32, c_void_p, c_double, c_int]
    dll.gsiso_loop_outcome.restype = c_int
    dll.gsiso_loop_outcome.argtypes = [c_void_p, POINTER(c_int), POINTER(c_double)]
    return lib


def configure(archive, timeout: float | None, exclusive: bool = False,
              group: str | None = None) -> None:
    """Tell the shim what the next fmi2Instantiate runs: `archive`'s binary in a host process
    (shared with the other instances of its `group`, by default those of the same binary,
    unless `exclusive` or the FMU can be instantiated only once per process), the call timeout
    (s, None = none) and which Real outputs to cache."""
    lib = shim_library()
    real = {n: v for n, v in archive.variables.items() if v.type == "Real"}
    outs = [n for n in archive.outputs if n in real]
    ins = [n for n in archive.inputs if n in real]
    col = {n: j for j, n in enumerate(ins)}
    dep = bytearray(len(outs) * len(ins))
    for i, name in enumerate(outs):
        for d in archive.output_dependencies.get(name, ()):
            if d in col:
                dep[i * len(ins) + col[d]] = 1
    out_vr = (c_uint32 * max(1, len(outs)))(*[real[n].vr for n in outs])
    in_vr = (c_uint32 * max(1, len(ins)))(*[real[n].vr for n in ins])
    _preload_python(archive)
    status = lib._dll.gsiso_configure(
        str(host_executable()).encode(), str(archive.binary_path).encode(),
        archive.label.encode(), float(timeout or 0.0), len(outs), out_vr, len(ins), in_vr,
        bytes(dep) or b"\0", int(archive.max_output_derivative_order >= 1),
        int(exclusive or archive.only_once_per_process),
        group.encode() if group is not None else binary_group(archive.binary_path))
    if status != 0:
        from harness.fmu.errors import FmuCheckError
        raise FmuCheckError(f"{archive.label}: too many outputs or too long a path for the "
                            "isolated process")


def binary_group(binary) -> bytes:
    """The default host group of a binary's instances: its content's digest (every archive
    unpacks a copy of its own, so equal binaries are told by content, not path)."""
    st = Path(binary).stat()
    return _digest(str(binary), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=256)
def _digest(binary: str, mtime_ns: int, size: int) -> bytes:
    import hashlib
    return hashlib.sha256(Path(binary).read_bytes()).hexdigest().encode()


def state(handle) -> tuple[int, int]:
    """(ALIVE | SIGNALLED | EXITED | TIMED_OUT, signal or exit status) of an isolated instance;
    `handle` None: of the host of the last fmi2Instantiate that failed."""
    detail = c_int()
    dll = shim_library()._dll
    st = (dll.gsiso_failed_state(ctypes.byref(detail)) if handle is None
          else dll.gsiso_state(handle, ctypes.byref(detail)))
    return st, detail.value


def blame(handle) -> tuple[int, str, int, tuple[float, float] | None] | None:
    """The queued call whose failure a later call on `handle` (or any isolated instance)
    reported, or the call a host process died in: (its instance's handle, function, status,
    (t, t + h) of its step or None); None when the failure is the call's own."""
    fn, status, step, t, h = c_char_p(), c_int(), c_int(), c_double(), c_double()
    who = shim_library()._dll.gsiso_blame(ctypes.byref(fn), ctypes.byref(status),
                                          ctypes.byref(step), ctypes.byref(t), ctypes.byref(h))
    if not who:
        return None
    return who, fn.value.decode(), status.value, (t.value, t.value + h.value) if step.value else None


#: gsiso_loop_outcome: how a loop's last iteration in a host ended
LOOP_CONVERGED, LOOP_NOT_CONVERGED, LOOP_FAILED, LOOP_NONFINITE = range(4)


def define_loop(calls: list[tuple], ntorn: int, tolerance: float, max_iterations: int):
    """The host of the loop's instances iterates it (`shim.c` gsiso_loop_define): `calls` are
    ``(set, handle, vrs, n, ptr, src, srcbuf, a, b, check)`` as addresses (0: none), the first
    `ntorn` the torn sets. Returns the loop's handle, or None when its instances are not all in
    one host or it does not fit one message. The executor then calls `loop_functions()`."""
    import numpy as np
    desc = np.array(calls, dtype=np.int64).reshape(-1)
    handle = shim_library()._dll.gsiso_loop_define(len(calls), ntorn, desc.ctypes.data,
                                                   float(tolerance), int(max_iterations))
    return handle or None


def loop_functions() -> tuple[int, int]:
    """The addresses of the shim's gsiso_loop_run (one point's iteration, with fmi2GetReal's
    signature) and gsiso_loop_read (the no-op standing in for each get of the loop)."""
    dll = shim_library()._dll
    return (ctypes.cast(dll.gsiso_loop_run, c_void_p).value,
            ctypes.cast(dll.gsiso_loop_read, c_void_p).value)


def loop_outcome(handle) -> tuple[int, int, float]:
    """(LOOP_*, iterations, last residual) of the loop's last iteration in its host."""
    it, res = c_int(), c_double()
    outcome = shim_library()._dll.gsiso_loop_outcome(handle, ctypes.byref(it), ctypes.byref(res))
    return outcome, it.value, res.value


def messages() -> int:
    """Messages the shim has sent to host processes (all instances, since it was loaded)."""
    return shim_library()._dll.gsiso_messages()


PROFILE_KEYS = ("messages", "wake", "host_work", "master_ahead", "master_wait", "reply",
                "host_slept", "master_slept", "decisions", "spin_decisions")


def profile() -> dict[str, float]:
    """Where the messages' time went since the shim was loaded, summed (s; counts for
    `messages` and the two `*_slept`), with $GRIDSYNC_ISOLATION_PROFILE=1 in the environment
    when the hosts started (else zeros): `wake` from the master's post to the host beginning
    the message, `host_work` the host running it, `master_ahead` the master's own work
    between posting and waiting for the reply, `master_wait` its wait, `reply` from the
    host's reply to the master seeing it; `host_slept` / `master_slept`: messages whose wait
    ended in a futex sleep rather than a spin; `decisions` whether to spin (the shim measures
    both ways every few thousand messages), `spin_decisions` of them for spinning (these two
    are counted without $GRIDSYNC_ISOLATION_PROFILE too)."""
    out = (c_double * 10)()
    shim_library()._dll.gsiso_profile(out)
    return dict(zip(PROFILE_KEYS, out))


def host_instances(handle) -> int:
    """How many instances the host process of `handle` serves."""
    return shim_library()._dll.gsiso_host_instances(handle)


def discard(handle) -> None:
    """Forget an instance without calling its FMU again (after fmi2Fatal); its host process
    ends when no other instance uses it."""
    shim_library()._dll.gsiso_discard(handle)


def pid(handle) -> int:
    return shim_library()._dll.gsiso_pid(handle)


def set_deadline(handle, deadline: float, run_timeout: float) -> None:
    """Kill the instance's host process if a call is still running at `deadline`
    (`time.monotonic()` s: the same clock as the shim's CLOCK_MONOTONIC)."""
    shim_library()._dll.gsiso_set_deadline(handle, deadline, run_timeout)


#: what a binary that embeds Python (pythonfmu) leaves to the process that loads it
_PYTHON_SYMBOLS = (b"Py_Initialize", b"_Py_NoneStruct", b"PyGILState_Ensure")


def python_library() -> str | None:
    """The running interpreter's libpython (None when it is linked statically)."""
    import sys
    import sysconfig
    from pathlib import Path as _Path
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        for folder in (sysconfig.get_config_var("LIBDIR"), _Path(sys.base_prefix) / "lib"):
            if name and folder and (_Path(folder) / name).is_file():
                return str(_Path(folder) / name)
    return None


_SAVED: dict[str, str | None] = {}
_HOST_ENV = ("GRIDSYNC_HOST_PRELOAD", "PYTHONPATH", "PYTHONHOME")


def _preload_python(archive) -> None:
    """The host of an FMU whose binary embeds Python loads this interpreter's libpython first
    and finds this interpreter's modules (PYTHONHOME, PYTHONPATH = this process's sys.path):
    set in the environment the host inherits when fmi2Instantiate starts it, and put back by
    `restore_environment` once it has."""
    import os
    import sys
    restore_environment()
    from pathlib import Path as _Path
    # the binary the host loads, and the FMI 3.0 binary behind the adapter
    binaries = [_Path(archive.binary_path)] + sorted(
        (_Path(archive.unzip_dir) / "binaries").rglob("*.so"))
    embeds = False
    for binary in binaries:
        try:
            data = binary.read_bytes()
        except OSError:
            continue
        if any(sym in data for sym in _PYTHON_SYMBOLS):
            embeds = True
            break
    library = python_library() if embeds else None
    if library is None:
        return
    _SAVED.update({k: os.environ.get(k) for k in _HOST_ENV})
    os.environ["GRIDSYNC_HOST_PRELOAD"] = library
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    os.environ["PYTHONHOME"] = sys.base_prefix


def restore_environment() -> None:
    """The environment as it was before `_preload_python` (after the host has started)."""
    import os
    for key, value in _SAVED.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value
    _SAVED.clear()
