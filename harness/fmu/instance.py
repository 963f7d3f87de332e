"""One FMU instance: lifecycle calls, typed get/set, and the raw handles the master's hot loop uses.

`isolated=True` runs the instance in its own host process (`harness.fmu.isolation`): `lib` is
then the isolation shim, which has the same FMI functions, so callers see no difference except
that a crash or hang of the FMU becomes an `FmuProcessError` instead of ending this process.
"""
from __future__ import annotations

import ctypes
import weakref
from collections import deque
from ctypes import byref, c_char_p, c_double, c_int, c_uint

from harness.fmu.archive import FmuArchive, Variable
from harness.fmu.errors import FmuCallError, FmuCheckError, FmuProcessError
from harness.fmu.fmi2 import drop_callbacks, make_callbacks

fmi2CoSimulation = 1
#: log categories turned on: the ones that carry warnings and errors (all others stay off)
_WANTED = ("error", "fatal", "warning", "discard")
#: isolated instances by handle: a failure one call reports may be another instance's
_ISOLATED: "weakref.WeakValueDictionary[int, Instance]" = weakref.WeakValueDictionary()


class Instance:
    def __init__(self, archive: FmuArchive, name: str, *, isolated: bool = False,
                 call_timeout: float | None = None, own_host: bool = False,
                 host_group: str | None = None):
        """`call_timeout` (s, isolated only): an FMI call that takes longer kills the process;
        `own_host` (isolated only): a host process of its own, not shared with the other
        instances of the same binary; `host_group` (isolated only): share a host with the
        instances of this group instead of those of the same binary."""
        self.isolated = isolated
        if isolated:
            from harness.fmu import isolation
            isolation.configure(archive, call_timeout, exclusive=own_host, group=host_group)
            lib = isolation.shim_library()
        else:
            if archive.only_once_per_process and archive.instances > 0:
                raise FmuCheckError(f"{archive.label}: canBeInstantiatedOnlyOncePerProcess is set, "
                                    f"cannot create a second instance {name!r} in this process; "
                                    "run it in its own process (isolation = \"process\")")
            lib = archive.library
        self.archive, self.name = archive, name
        self.lib = lib
        self.messages: deque[tuple[int, str]] = deque(maxlen=100)   # (fmi2Status, text)
        self._freed = False
        self._terminated = False
        self._failed = 0          # 3 after fmi2Error, 4 after fmi2Fatal
        self._callbacks, self._env = make_callbacks(self.messages)
        handle = lib.fmi2Instantiate(name.encode(), fmi2CoSimulation, archive.guid.encode(),
                                     archive.resource_uri.encode(), byref(self._callbacks), 0, 1)
        if isolated:
            from harness.fmu import isolation
            isolation.restore_environment()
        self.handle = ctypes.c_void_p(handle)
        if not handle:
            drop_callbacks(self._env)
            err = self.error(3, "fmi2Instantiate")
            if type(err) is FmuCallError:    # not a crashed host: name the FMU file and its GUID
                messages = self._relevant()
                if isolated and any("undefined symbol: _Py" in m or "undefined symbol: Py" in m
                                    for m in messages):
                    messages.append("the FMU embeds a Python interpreter (e.g. built with "
                                    "pythonfmu) and needs the Python runtime of the importing "
                                    "process, which has no shared libpython to load into a "
                                    "host process: run it with isolation = \"none\"")
                err = FmuCallError(f"{name} ({archive.path}, GUID {archive.guid})",
                                   "fmi2Instantiate", 3, messages)
            raise err
        if not isolated:
            archive.instances += 1
        else:
            _ISOLATED[handle] = self
        # all categories off, then only those that carry warnings and errors back on (an FMU
        # without such categories keeps logging everything: its errors must not be lost)
        wanted = [c for c in archive.log_categories if any(w in c.lower() for w in _WANTED)]
        if wanted:
            cats = (c_char_p * len(wanted))(*[c.encode() for c in wanted])
            try:
                self.check(lib.fmi2SetDebugLogging(self.handle, 0, 0, None), "fmi2SetDebugLogging")
                self.check(lib.fmi2SetDebugLogging(self.handle, 1, len(wanted), cats),
                           "fmi2SetDebugLogging")
            except BaseException:
                self.close()      # nobody else holds the instance (or its host process)
                raise

    # --- status -----------------------------------------------------------------------------
    def _relevant(self) -> list[str]:
        """The logged warnings and errors; the last few messages when there are none."""
        bad = [text for status, text in self.messages if status > 0]
        return bad or [text for _, text in list(self.messages)[-3:]]

    def check(self, status: int, function: str) -> None:
        """Raise with the FMU's logged messages if `status` is Discard, Error or Fatal."""
        if status > 1:
            raise self.error(status, function)

    def error(self, status: int, function: str) -> FmuCallError:
        """The error for a failed call; remembers the FMI state it leaves the instance in.
        Isolated, the failure may be that of a queued call (fmi2DoStep) of this or another
        instance, or a host's death while it ran another instance: the error is then that
        call's, of that instance."""
        if self.isolated:
            from harness.fmu import isolation
            blamed = isolation.blame(self.handle) if self.handle.value else None
            if blamed is not None:
                who, bfunction, bstatus, step = blamed
                other = _ISOLATED.get(who)
                if other is not None:
                    err = other._error(bstatus if bstatus > 1 else status, bfunction)
                    if step is not None:
                        err = err.at_time(*step)
                        err.step = step
                    return err
        return self._error(status, function)

    def _error(self, status: int, function: str) -> FmuCallError:
        if status >= 3:
            self._failed = max(self._failed, status)
        if self.isolated:
            from harness.fmu import isolation
            state, detail = isolation.state(self.handle if self.handle.value else None)
            if state != isolation.ALIVE:
                return FmuProcessError(self.name, function, status, self._relevant(),
                                       fmu=self.archive.label, ended=state, detail=detail)
        return FmuCallError(self.name, function, status, self._relevant())

    # --- lifecycle ----------------------------------------------------------------------------
    def setup_experiment(self, start: float, stop: float | None = None) -> None:
        self.check(self.lib.fmi2SetupExperiment(self.handle, 0, 0.0, start, stop is not None,
                                                0.0 if stop is None else stop),
                   "fmi2SetupExperiment")

    def enter_initialization_mode(self) -> None:
        self.check(self.lib.fmi2EnterInitializationMode(self.handle), "fmi2EnterInitializationMode")

    def exit_initialization_mode(self) -> None:
        self.check(self.lib.fmi2ExitInitializationMode(self.handle), "fmi2ExitInitializationMode")

    def do_step(self, t: float, h: float) -> None:
        self.check(self.lib.fmi2DoStep(self.handle, t, h, 1), "fmi2DoStep")

    def terminate(self) -> None:
        # FMI 2.0: after fmi2Error only fmi2FreeInstance (or fmi2Reset) may be called
        if not self._terminated and not self._freed and not self._failed:
            self._terminated = True
            self.lib.fmi2Terminate(self.handle)

    def free(self) -> None:
        if not self._freed:
            self._freed = True
            # after fmi2Fatal no function of the FMU may be called at all: the instance leaks
            if self._failed < 4:
                self.lib.fmi2FreeInstance(self.handle)
            elif self.isolated:       # its host process goes, without another call of the FMU
                from harness.fmu import isolation
                isolation.discard(self.handle)
            drop_callbacks(self._env)
            if not self.isolated:
                self.archive.instances -= 1
            else:
                _ISOLATED.pop(self.handle.value, None)

    def set_deadline(self, deadline: float, run_timeout: float) -> None:
        """Isolated only: a call still running at `deadline` (`time.monotonic()`) is killed."""
        if self.isolated:
            from harness.fmu import isolation
            isolation.set_deadline(self.handle, deadline, run_timeout)

    # --- values -------------------------------------------------------------------------------
    def get(self, variables: list[Variable]) -> list:
        """Values of variables of any supported type, in order."""
        return [self._get_one(v) for v in variables]

    def _get_one(self, var: Variable):
        vr = c_uint(var.vr)
        if var.type == "Real":
            out = c_double()
            self.check(self.lib.fmi2GetReal(self.handle, byref(vr), 1, byref(out)), "fmi2GetReal")
            return out.value
        out = c_int()
        if var.type in ("Integer", "Enumeration"):
            self.check(self.lib.fmi2GetInteger(self.handle, byref(vr), 1, byref(out)), "fmi2GetInteger")
            return out.value
        if var.type == "Boolean":
            self.check(self.lib.fmi2GetBoolean(self.handle, byref(vr), 1, byref(out)), "fmi2GetBoolean")
            return bool(out.value)
        if var.type == "String":
            self._needs("fmi2GetString")
            text = c_char_p()
            self.check(self.lib.fmi2GetString(self.handle, byref(vr), 1, byref(text)), "fmi2GetString")
            return (text.value or b"").decode("utf-8", "replace")
        raise FmuCheckError(f"{self.archive.label}: {var.name!r} is a {var.type}; only Real, "
                            "Integer, Boolean and String variables are supported")

    def set(self, var: Variable, value) -> None:
        vr = c_uint(var.vr)
        if var.type != "String" and isinstance(value, str):
            raise FmuCheckError(f"{self.name}.{var.name}: {var.type} variable, got the string {value!r}")
        if var.type == "Real":
            try:
                v = c_double(float(value))
            except (TypeError, ValueError):
                raise FmuCheckError(f"{self.name}.{var.name}: expected a number, got {value!r}") from None
            self.check(self.lib.fmi2SetReal(self.handle, byref(vr), 1, byref(v)), "fmi2SetReal")
        elif var.type in ("Integer", "Enumeration"):
            if isinstance(value, float) and not value.is_integer() or isinstance(value, str):
                raise FmuCheckError(f"{self.name}.{var.name}: {var.type} variable, got {value!r}")
            v = c_int(int(value))
            self.check(self.lib.fmi2SetInteger(self.handle, byref(vr), 1, byref(v)), "fmi2SetInteger")
        elif var.type == "Boolean":
            if value not in (True, False, 0, 1):
                raise FmuCheckError(f"{self.name}.{var.name}: Boolean variable, got {value!r}")
            v = c_int(1 if value else 0)
            self.check(self.lib.fmi2SetBoolean(self.handle, byref(vr), 1, byref(v)), "fmi2SetBoolean")
        elif var.type == "String":
            if not isinstance(value, str):
                raise FmuCheckError(f"{self.name}.{var.name}: String variable, got {value!r}")
            self._needs("fmi2SetString")
            text = c_char_p(value.encode())
            self.check(self.lib.fmi2SetString(self.handle, byref(vr), 1, byref(text)), "fmi2SetString")
        else:
            raise FmuCheckError(f"{self.archive.label}: {var.name!r} is a {var.type}; only Real, "
                                "Integer, Boolean and String variables are supported")

    def _needs(self, function: str) -> None:
        if getattr(self.lib, function) is None:
            raise FmuCheckError(f"{self.archive.label}: the binary does not export {function}")

    def close(self) -> None:
        try:
            self.terminate()
        finally:
            self.free()
