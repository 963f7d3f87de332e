"""The ctypes face of executor.c: its structures, the build (cached by `harness.cbuild`) and
`Program`, the master's bound passes (`actions`, `derivatives`, `recording`) translated into
arrays of C actions.

Nothing is copied per step: the C actions point at the same FMU functions, value references
and numpy buffers as the Python actions, so both executors read and write the same memory.

With threads (`Program.parallel`), each list of calls that may run on several threads is cut
into levels (`levels`): a call goes one level after the last call on the same instance and
after the last call that wrote what it reads or touched what it writes (by address), so the
calls of a level are independent and every FMU, and every buffer, sees what it sees on one
thread.
"""
from __future__ import annotations

import ctypes
from ctypes import Structure, c_double, c_int, c_int64, c_size_t, c_void_p
from pathlib import Path

import numpy as np

from harness import cbuild

SOURCE = Path(__file__).with_name("executor.c")
#: no fused multiply-add: every product and sum rounds as numpy's do in the Python loop
FLAGS = ("-ffp-contract=off", "-fno-fast-math", "-pthread")
#: how long an idle thread of the pool spins before it sleeps (s), at least: the calls of one
#: point come microseconds apart, the points of two spans milliseconds apart (the executor
#: spins longer when the calls a point runs on one thread between two levels on the pool, the
#: network's, take longer: executor.c's SPIN_SLACK)
SPIN_S = 20e-6
#: a level's calls go to the pool only when that saves at least this much wall time per point
#: (s): waking the threads and waiting for the last one costs a microsecond or two
DISPATCH_S = 3e-6
#: every 4096 points, time 256 points alternately in order and on the pool (blocks of 16; 32
#: when the pool is 1.25x slower by then), and run the rest the faster way (on a machine whose
#: other load leaves the threads no core, the pool is slower; the period then doubles, up to
#: 65536 points; after the pool won by 1.25x the next three periods skip the timing)
ADAPTIVE = True

GET_REAL, SET_REAL, GET_DER, SET_DER, GET_INT = range(5)
OK, DONE, EVENT, FULL, LIMIT = 0, 1, 2, 3, 4
FMU_ERROR, LOOP, NONFINITE = -1, -2, -3


class NativeUnavailable(Exception):
    """The executor cannot be built or loaded here (the reason is the message)."""


class Action(Structure):
    _fields_ = [("fn", c_void_p), ("handle", c_void_p), ("vrs", c_void_p), ("n", c_size_t),
                ("orders", c_void_p), ("ptr", c_void_p), ("srcbuf", c_void_p), ("src", c_void_p),
                ("dst", c_void_p), ("a", c_void_p), ("b", c_void_p), ("ibuf", c_void_p),
                ("kind", c_int), ("id", c_int), ("slot", c_int), ("pad", c_int)]


class Segment(Structure):
    _fields_ = [("loop", c_int), ("torn0", c_int), ("ntorn", c_int), ("body0", c_int),
                ("nbody", c_int)]


class Stepper(Structure):
    _fields_ = [("fn", c_void_p), ("handle", c_void_p), ("id", c_int), ("pad", c_int)]


class ProgramStruct(Structure):
    _fields_ = [("actions", c_void_p), ("segments", c_void_p), ("nsegments", c_int),
                ("dsegments", c_void_p), ("ndsegments", c_int),
                ("jsets0", c_int), ("njsets", c_int), ("jgets0", c_int), ("njgets", c_int),
                ("jdsets0", c_int), ("njdsets", c_int), ("jdgets0", c_int), ("njdgets", c_int),
                ("extras0", c_int), ("nextras", c_int),
                ("steppers", c_void_p), ("nsteppers", c_int), ("ncols", c_int),
                ("row_idx", c_void_p), ("row_scale", c_void_p), ("row_offset", c_void_p),
                ("values", c_void_p), ("times", c_void_p), ("rows", c_void_p),
                ("row_cap", c_int), ("pad", c_int),
                ("pool", c_void_p), ("plists", c_void_p), ("nplists", c_int),
                ("steppers_pl", c_int), ("seg_pl", c_void_p), ("dseg_pl", c_void_p),
                ("jsets_pl", c_int), ("jgets_pl", c_int), ("jdsets_pl", c_int),
                ("jdgets_pl", c_int), ("point_pl", c_int), ("wrap_pl", c_int),
                ("wrap_split", c_int), ("pad3", c_int), ("wrap_from", c_void_p)]


class PList(Structure):
    _fields_ = [("nlevels", c_int), ("pad", c_int), ("level0", c_void_p),
                ("order", c_void_p), ("chain", c_void_p), ("rank", c_void_p), ("pinned", c_void_p),
                ("cost", c_void_p), ("cost_total", c_void_p), ("part", c_void_p),
                ("part0", c_void_p), ("spread", c_void_p)]


class State(Structure):
    _fields_ = [("time", c_double), ("grid_t0", c_double), ("step", c_double), ("eps", c_double),
                ("end", c_double), ("until", c_double), ("k", c_int64),
                ("events_on", c_int), ("has_event", c_int), ("te", c_double),
                ("record", c_int), ("has_interval", c_int),
                ("start", c_double), ("interval", c_double), ("next_out", c_double),
                ("same_point", c_double),
                ("iterate", c_int), ("max_iterations", c_int), ("tolerance", c_double),
                ("jacobi", c_int), ("extrapolate", c_int), ("check_finite", c_int),
                ("nrows", c_int), ("wall_limit", c_double),
                ("points", c_int64), ("max_points", c_int64),
                ("pause_at", c_double),
                ("profile", c_int), ("pad2", c_int), ("fmu_seconds", c_double),
                ("err_status", c_int), ("err_id", c_int), ("err_phase", c_int),
                ("err_segment", c_int), ("err_slot", c_int), ("err_derivative", c_int),
                ("err_residual", c_double), ("t_from", c_double), ("t_to", c_double)]


_lib = None
_failure: str | None = None


def library():
    """The executor's shared library, built (or found in the cache) and loaded once per process.

    Raises `NativeUnavailable` with the reason (no compiler, a failed build, a layout mismatch)."""
    global _lib, _failure
    if _lib is not None:
        return _lib
    try:
        path = cbuild.build("gridsync_executor", {"executor.c": SOURCE.read_text()}, flags=FLAGS)
        lib = ctypes.CDLL(str(path))
    except (cbuild.CompilerNotFound, cbuild.CompileError, OSError) as exc:
        raise NativeUnavailable(str(exc).splitlines()[0]) from None
    sizes = (c_int64 * 6)()
    lib.gs_sizes(sizes)
    expected = [ctypes.sizeof(s) for s in (Action, Segment, Stepper, ProgramStruct, State, PList)]
    if list(sizes) != expected:
        raise NativeUnavailable(f"structure layout mismatch (C {list(sizes)}, Python {expected})")
    for name in ("gs_span", "gs_finish_point", "gs_record_row"):
        fn = getattr(lib, name)
        fn.restype = c_int
        fn.argtypes = [c_void_p, c_void_p]
    lib.gs_pool_create.restype = c_void_p
    lib.gs_pool_create.argtypes = [c_int, c_double, c_double, c_int]
    lib.gs_pool_stats.restype = None
    lib.gs_pool_stats.argtypes = [c_void_p, c_void_p]
    lib.gs_pool_trace.restype = c_int
    lib.gs_pool_trace.argtypes = [c_void_p, c_void_p]
    lib.gs_pool_destroy.restype = None
    lib.gs_pool_destroy.argtypes = [c_void_p]
    _lib = lib
    return lib


def address(obj) -> int | None:
    """The address behind a ctypes pointer, array, function or numpy array (None for None)."""
    if obj is None:
        return None
    if isinstance(obj, np.ndarray):
        return obj.ctypes.data
    if isinstance(obj, ctypes.Array):
        return ctypes.addressof(obj)
    return ctypes.cast(obj, c_void_p).value


class Program:
    """The C program of one master: actions, segments, steppers, the row buffer.

    `meta[id]` is ``(instance, function name, timed)`` of the call with that id, for error
    messages (`timed`: the Python loop reports its time: all but the recording's reads);
    `loops[g]` / `dloops[g]` the `Loop` of value / derivative segment g."""

    def __init__(self, values: np.ndarray, dvalues: np.ndarray, row_capacity: int):
        self._keep: list = []                # everything the C side points into
        self.values, self.dvalues = values, dvalues
        self.actions: list[Action] = []
        self.meta: list[tuple] = []
        self.segments: list[Segment] = []
        self.dsegments: list[Segment] = []
        self.loops: list = []
        self.dloops: list = []
        self.hosted: set[int] = set()        # value segments iterated in an FMU host
        self.host_loops: list = []
        self.ranges: dict[str, tuple[int, int]] = {}
        self.steppers: list[Stepper] = []
        self.row_capacity = row_capacity
        #: per call id: (instance handle, addresses read, addresses written), for `levels`
        self.access: dict[int, tuple[int, frozenset, frozenset]] = {}
        self.pool: int | None = None
        self.nthreads = 1
        self._plists: list[PList] = []
        self.plist_arrays: list[dict[str, np.ndarray]] = []   # each list's arrays, as C sees them
        self._seg_pl = self._dseg_pl = None
        self._lists = {"jsets": -1, "jgets": -1, "jdsets": -1, "jdgets": -1, "steppers": -1,
                       "point": -1, "wrap": -1}
        self._wrap_split, self._wrap_from = 0, None

    def _meta_id(self, inst, fname: str, timed: bool = True) -> int:
        self.meta.append((inst, fname, timed))
        return len(self.meta) - 1

    def _note_access(self, a: Action, srcbuf: np.ndarray, src) -> None:
        span = frozenset(range(a.ptr, a.ptr + 8 * a.n, 8))
        if a.kind in (GET_REAL, GET_DER):
            reads, writes = frozenset(), span
        elif src is None:
            reads, writes = span, frozenset()
        else:
            base = srcbuf.ctypes.data
            reads = frozenset(base + 8 * int(i) for i in src)
            writes = frozenset(range(a.dst, a.dst + 8 * a.n, 8))
        self.access[a.id] = (a.handle, reads, writes)

    def _value_action(self, action: tuple, kind: int) -> Action:
        fn, handle, vrs_, n, ptr_, copy, inst, fname = action
        a = Action(fn=address(fn), handle=handle.value, vrs=address(vrs_), n=n.value,
                   ptr=address(ptr_), kind=kind, id=self._meta_id(inst, fname), slot=-1)
        if kind == GET_REAL:
            a.slot = (address(ptr_) - self.values.ctypes.data) // self.values.itemsize
        if copy is not None:
            src, dst, mul, add = copy
            a.srcbuf, a.src, a.dst = self.values.ctypes.data, address(src), address(dst)
            a.a, a.b = address(mul), address(add)
            self._keep.append(copy)
        self._note_access(a, self.values, None if copy is None else copy[0])
        self._keep.append(action)
        return a

    def _derivative_action(self, action: tuple) -> Action:
        fn, handle, vrs_, n, orders, ptr_, copy, inst, fname = action
        kind = GET_DER if fname == "fmi2GetRealOutputDerivatives" else SET_DER
        a = Action(fn=address(fn), handle=handle.value, vrs=address(vrs_), n=n.value,
                   orders=address(orders), ptr=address(ptr_), kind=kind,
                   id=self._meta_id(inst, fname), slot=-1)
        if copy is not None:
            src, dst, mul = copy
            a.srcbuf, a.src, a.dst, a.a = (self.dvalues.ctypes.data, address(src), address(dst),
                                           address(mul))
            self._keep.append(copy)
        self._note_access(a, self.dvalues, None if copy is None else copy[0])
        self._keep.append(action)
        return a

    def _add(self, name: str, actions: list[Action]) -> tuple[int, int]:
        first = len(self.actions)
        self.actions += actions
        self.ranges[name] = (first, len(actions))
        return first, len(actions)

    def value_pass(self, segments, jacobi_sets, jacobi_gets, host_loop=None) -> None:
        """`host_loop(loop, torn, body)`: a `hostloop.HostLoop` that iterates that loop in the
        host process of its FMUs, or None (the executor iterates it)."""
        def kind(a):
            return GET_REAL if a[7] == "fmi2GetReal" else SET_REAL
        for loop, torn, body in segments:
            hosted = host_loop(loop, torn, body) if host_loop is not None and loop else None
            if hosted is not None:
                self._hosted_segment(hosted, loop, torn + body)
                continue
            t0, nt = self._add("", [self._value_action(a, kind(a)) for a in torn])
            b0, nb = self._add("", [self._value_action(a, kind(a)) for a in body])
            self.segments.append(Segment(int(loop is not None), t0, nt, b0, nb))
            self.loops.append(loop)
        self._add("jsets", [self._value_action(a, SET_REAL) for a in jacobi_sets])
        self._add("jgets", [self._value_action(a, GET_REAL) for a in jacobi_gets])

    def _hosted_segment(self, hosted, loop, actions) -> None:
        """A loop iterated in its host: a plain segment of the shim's one call for the whole
        iteration, then a no-op read per get of the loop, so that the executor checks the
        values the host returned as it checks its own reads."""
        run_fn, read_fn = hosted.functions
        run = Action(fn=run_fn, handle=hosted.handle, n=0, kind=GET_REAL,
                     id=self._meta_id(hosted, "fmi2GetReal", False), slot=-1)
        self.access[run.id] = (hosted.handle, frozenset(), frozenset())
        reads = [self._value_action((ctypes.c_void_p(read_fn),) + a[1:], GET_REAL)
                 for a in actions if a[7] == "fmi2GetReal"]
        b0, nb = self._add("", [run] + reads)
        self.hosted.add(len(self.segments))
        self.segments.append(Segment(0, b0, 0, b0, nb))
        self.loops.append(loop)
        self.host_loops.append(hosted)

    def derivative_pass(self, segments, jacobi_sets, jacobi_gets) -> None:
        for loop, torn, body in segments:
            t0, nt = self._add("", [self._derivative_action(a) for a in torn])
            b0, nb = self._add("", [self._derivative_action(a) for a in body])
            self.dsegments.append(Segment(int(loop is not None), t0, nt, b0, nb))
            self.dloops.append(loop)
        self._add("jdsets", [self._derivative_action(a) for a in jacobi_sets])
        self._add("jdgets", [self._derivative_action(a) for a in jacobi_gets])

    def recording(self, extra_reads, row_idx, row_affine, ncols: int) -> None:
        acts = []
        for action in extra_reads:
            fn, handle, vrs_, n, ptr_, conv, inst, fname = action
            a = Action(fn=address(fn), handle=handle.value, vrs=address(vrs_), n=n.value,
                       ptr=address(ptr_), id=self._meta_id(inst, fname, False), slot=-1)
            if conv is None:
                a.kind = GET_REAL
                a.slot = (address(ptr_) - self.values.ctypes.data) // self.values.itemsize
            else:
                a.kind, a.ibuf, a.dst = GET_INT, address(conv[0]), address(conv[1])
            self._keep.append(action)
            acts.append(a)
        self._add("extras", acts)
        self.row_idx = np.ascontiguousarray(row_idx, dtype=np.intp)
        self.row_affine = None if row_affine is None else tuple(
            np.ascontiguousarray(x, dtype=float) for x in row_affine)
        self.ncols = ncols
        self.times = np.zeros(self.row_capacity)
        self.rows = np.zeros((self.row_capacity, max(1, ncols)))

    def stepper(self, fn, handle, inst) -> None:
        self.steppers.append(Stepper(fn=address(fn), handle=handle.value,
                                     id=self._meta_id(inst, "fmi2DoStep")))

    def parallel(self, library, nthreads: int, pinned, iterate: bool, jacobi: bool = False,
                 extrapolate: bool = False, isolated=None) -> bool:
        """Run the independent calls on a pool of `nthreads` (this thread among them): the
        steppers, the value and derivative segments (loops only when they are not iterated)
        and the Jacobi lists, cut into levels. With Gauss-Seidel coupling and no iterated loop,
        a point without an event runs its steps and passes (the derivative pass when
        `extrapolate`) as one list, so that each converter's step, reads and sets are one
        chain on one thread. `pinned(instance)`: its calls stay on this thread.
        `isolated(instance)` (None: none is): its calls go through the isolation shim, whose
        queued calls are not chained with the reads after them (`fuse`). False when the pool
        cannot be started (the program stays serial)."""
        pool = library.gs_pool_create(nthreads, SPIN_S, DISPATCH_S, int(ADAPTIVE))
        if not pool:
            return False
        self.pool, self.nthreads = pool, nthreads
        self._pinned = pinned
        self._isolated = isolated or (lambda inst: False)

        def segment_tasks(sg):
            return list(range(sg.torn0, sg.body0 + sg.nbody))

        def segment_lists(segments, hosted=frozenset()):
            out = []
            for g, sg in enumerate(segments):
                if (sg.loop and iterate) or g in hosted:
                    out.append(-1)
                else:
                    out.append(self._plist(segment_tasks(sg)))
            return np.array(out or [-1], dtype=np.int32)
        self._seg_pl = segment_lists(self.segments, self.hosted)
        self._dseg_pl = segment_lists(self.dsegments)
        for name in ("jsets", "jgets", "jdsets", "jdgets"):
            first, count = self.ranges.get(name, (0, 0))
            self._lists[name] = self._plist(list(range(first, first + count)))
        self._lists["steppers"] = self._plist([-1 - i for i in range(len(self.steppers))])
        passes = self.segments + (self.dsegments if extrapolate else [])
        if not jacobi and not self.hosted and not (iterate and any(sg.loop for sg in passes)):
            tasks = [-1 - i for i in range(len(self.steppers))]
            for sg in passes:
                tasks += segment_tasks(sg)
            self._lists["point"] = self._plist(tasks)
            self._wrap()
        return True

    def _wrap(self) -> None:
        """The point list's last level and its first as one list (`wrap`), when they make one
        level: the calls on an instance in the last level (a converter's derivative sets) and
        in the first (its step and its first reads) are then one chain, and a pooled point
        synchronizes the pool once less (executor.c's `wrapping`). Its calls of the earlier
        point rank before the later point's (a failure is reported at the earlier point)."""
        point = self._lists["point"]
        if point < 0:
            return
        arrays = self.plist_arrays[point]
        level0, order = arrays["level0"], arrays["order"]
        if len(level0) < 3:
            return
        last = [int(t) for t in order[level0[-2]:level0[-1]]]
        first = [int(t) for t in order[level0[0]:level0[1]]]
        index = self._plist(last + first, split=len(last))
        if index < 0:
            return
        wrap = self.plist_arrays[index]
        if len(wrap["level0"]) != 2:          # not one level: no gain, the list is not used
            self.plist_arrays.pop()
            self._plists.pop()
            return

        def heads(a, b):
            return {self._handle(int(order[p])): p for p in range(a, b) if arrays["chain"][p]}
        in_last, in_first = heads(level0[-2], level0[-1]), heads(level0[0], level0[1])
        wrap_from = np.full(2 * len(wrap["order"]), -1, dtype=np.int32)
        for pos, task in enumerate(wrap["order"]):
            if wrap["chain"][pos]:
                handle = self._handle(int(task))
                wrap_from[2 * pos] = in_last.get(handle, -1)
                wrap_from[2 * pos + 1] = in_first.get(handle, -1)
        self._keep.append(wrap_from)
        self._lists["wrap"], self._wrap_split, self._wrap_from = index, len(last), wrap_from

    def _task(self, task: int) -> tuple[int, tuple[int, frozenset, frozenset]]:
        """A task's meta id and what it touches: (its instance's handle, reads, writes)."""
        if task < 0:
            st = self.steppers[-1 - task]
            return st.id, (st.handle, frozenset(), frozenset())
        a = self.actions[task]
        return a.id, self.access[a.id]

    def _handle(self, task: int) -> int:
        """The instance a task calls (its handle)."""
        return self._task(task)[1][0]

    def _plist(self, tasks: list[int], split: int | None = None) -> int:
        """The list of these tasks (action indices, stepper i as -1 - i) in fused levels
        (`fuse`); -1 when no level has two chains (nothing to run side by side). `split`: the
        tasks from there on rank after those before it (failures are reported in rank order)."""
        ids, accesses, queued = [], [], []
        for task in tasks:
            ident, access = self._task(task)
            ids.append(ident)
            accesses.append(access)
            shim = 1 if task < 0 or self.actions[task].kind in (SET_REAL, SET_DER) else -1
            queued.append(shim if self._isolated(self.meta[ident][0]) else 0)
        level = levels(accesses)
        groups = fuse(accesses, level, queued)
        if not groups or max(len(g) for g in groups) < 2:
            return -1
        # a call's rank: its place in level order, the order failures are reported in
        later = (lambda k: 0) if split is None else (lambda k: int(k >= split))
        unfused = {k: r for r, k in enumerate(sorted(range(len(tasks)),
                                                     key=lambda k: (later(k), level[k], k)))}
        order, chain, rank, level0 = [], [], [], [0]
        for group in groups:
            for calls in group:
                for j, k in enumerate(calls):
                    order.append(tasks[k])
                    chain.append(len(calls) if j == 0 else 0)
                    rank.append(unfused[k])
            level0.append(len(order))
        nlevels = len(groups)
        heads_pinned = [int(self._pinned(self.meta[ids[k]][0])) if j == 0 else 0
                        for group in groups for calls in group for j, k in enumerate(calls)]
        arrays = dict(
            level0=np.array(level0, dtype=np.int32), order=np.array(order, dtype=np.int32),
            chain=np.array(chain, dtype=np.int32), rank=np.array(rank, dtype=np.int32),
            pinned=np.array(heads_pinned, dtype=np.int32),
            cost=np.full(len(order), np.inf), cost_total=np.zeros(len(order)),
            part=np.zeros(len(order), dtype=np.int32),
            part0=np.zeros(nlevels * (self.nthreads + 3), dtype=np.int32),
            spread=np.zeros(nlevels, dtype=np.int32))
        self._keep.append(arrays)
        self.plist_arrays.append(arrays)
        self._plists.append(PList(nlevels=nlevels,
                                  **{k: v.ctypes.data for k, v in arrays.items()}))
        return len(self._plists) - 1

    def spread_levels(self) -> int:
        """How many levels the last partition sends to the pool (0 before the first)."""
        return int(sum(a["spread"].sum() for a in self.plist_arrays))

    def finish(self) -> ProgramStruct:
        """The C structure (valid while this object lives)."""
        def array(kind, items):
            arr = (kind * max(1, len(items)))(*items)
            self._keep.append(arr)
            return ctypes.addressof(arr)
        r = self.ranges
        p = ProgramStruct(
            actions=array(Action, self.actions),
            segments=array(Segment, self.segments), nsegments=len(self.segments),
            dsegments=array(Segment, self.dsegments), ndsegments=len(self.dsegments),
            jsets0=r["jsets"][0], njsets=r["jsets"][1], jgets0=r["jgets"][0], njgets=r["jgets"][1],
            jdsets0=r.get("jdsets", (0, 0))[0], njdsets=r.get("jdsets", (0, 0))[1],
            jdgets0=r.get("jdgets", (0, 0))[0], njdgets=r.get("jdgets", (0, 0))[1],
            extras0=r["extras"][0], nextras=r["extras"][1],
            steppers=array(Stepper, self.steppers), nsteppers=len(self.steppers),
            ncols=self.ncols, row_idx=self.row_idx.ctypes.data,
            row_scale=None if self.row_affine is None else self.row_affine[0].ctypes.data,
            row_offset=None if self.row_affine is None else self.row_affine[1].ctypes.data,
            values=self.values.ctypes.data, times=self.times.ctypes.data,
            rows=self.rows.ctypes.data, row_cap=self.row_capacity)
        p.point_pl = p.wrap_pl = -1
        if self.pool is not None:
            lists = self._lists
            p.point_pl, p.wrap_pl, p.wrap_split = lists["point"], lists["wrap"], self._wrap_split
            if self._wrap_from is not None:
                p.wrap_from = self._wrap_from.ctypes.data
            p.pool, p.plists, p.nplists = self.pool, array(PList, self._plists), len(self._plists)
            p.seg_pl, p.dseg_pl = self._seg_pl.ctypes.data, self._dseg_pl.ctypes.data
            p.steppers_pl, p.jsets_pl, p.jgets_pl = (lists["steppers"], lists["jsets"],
                                                     lists["jgets"])
            p.jdsets_pl, p.jdgets_pl = lists["jdsets"], lists["jdgets"]
        self.struct = p
        return p


def levels(accesses: list[tuple[int, frozenset, frozenset]]) -> list[int]:
    """The level of each call ``(instance, reads, writes)`` of a list run in order: one after
    the last call on its instance, after the last write of what it reads, and after the last
    read or write of what it writes. Calls of one level can run in any order, or at once."""
    last_on: dict[int, int] = {}
    written: dict[int, int] = {}
    read: dict[int, int] = {}
    out = []
    for handle, reads, writes in accesses:
        lv = last_on.get(handle, -1) + 1
        for a in reads:
            lv = max(lv, written.get(a, -1) + 1)
        for a in writes:
            lv = max(lv, written.get(a, -1) + 1, read.get(a, -1) + 1)
        out.append(lv)
        last_on[handle] = lv
        for a in reads:
            read[a] = max(read.get(a, -1), lv)
        for a in writes:
            written[a] = lv
    return out


def fuse(accesses: list[tuple[int, frozenset, frozenset]], level: list[int],
         queued: list[int] | None = None) -> list[list[list[int]]]:
    """Consecutive levels joined where no synchronization between them is needed: a level joins
    the group before it when each of its calls touches, of what the group's calls read or
    wrote, only what calls on its own instance did. The group's calls on one instance are then
    a chain, run in order on one thread, and its chains are independent.

    `queued[k]` (None: all 0) marks the calls of isolated instances: 1 for a call the isolation
    shim queues (a step, a set), -1 for one that needs the host's answer (a get). A call that
    needs an answer does not join a group in which its instance queued a call: the shim sends
    one message per host when every instance of it has queued its step, and flushes every host
    at the first read, so a chain of one instance's step and its reads would cost a message per
    instance instead of one per host. The level after the steps then starts a new group.

    Returns the groups in order, each a list of chains (call indices in list order), the chains
    ordered by their first call's level and index."""
    by_level: dict[int, list[int]] = {}
    for k, lv in enumerate(level):
        by_level.setdefault(lv, []).append(k)
    groups: list[list[list[int]]] = []
    chains: dict[int, list[int]] = {}
    writer: dict[int, int] = {}       # address -> the instance that wrote it in the group
    reader: dict[int, int | None] = {}  # address -> the instance that read it (None: several)

    queued_on: set[int] = set()       # the isolated instances that queued a call in the group

    def fits(handle, reads, writes, q) -> bool:
        if q < 0 and handle in queued_on:
            return False
        for a in reads:
            if writer.get(a, handle) != handle:
                return False
        for a in writes:
            if writer.get(a, handle) != handle or reader.get(a, handle) != handle:
                return False
        return True

    for lv in sorted(by_level):
        calls = by_level[lv]
        if not groups or not all(fits(*accesses[k], queued[k] if queued else 0) for k in calls):
            groups.append([])
            chains, writer, reader = {}, {}, {}
            queued_on = set()
        for k in calls:
            handle, reads, writes = accesses[k]
            if queued and queued[k] > 0:
                queued_on.add(handle)
            chain = chains.get(handle)
            if chain is None:
                chain = chains[handle] = []
                groups[-1].append(chain)
            chain.append(k)
            for a in reads:
                reader[a] = handle if reader.get(a, handle) == handle else None
            for a in writes:
                writer[a] = handle
    return groups


__all__ = ["NativeUnavailable", "Program", "State", "fuse", "levels", "library"]
