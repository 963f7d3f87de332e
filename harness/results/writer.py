"""A recorder that streams rows to CSV (and Parquet) in chunks while the master runs.

Rows are written in chunks: `write(t, row)` buffers a row and the buffer is handed to the
writer thread (`background.py`) when it holds `CHUNK_ROWS` rows or `CHUNK_SECONDS` s of wall
time have passed since the last hand-over; `write_rows(times, rows)` (the native executor's
chunks) is handed over at once. The thread formats and writes the CSV (written and flushed per
chunk) while the master steps on. So a run that dies part way (even a crash of the process)
loses at most three chunks: the one being filled, the one waiting and the one being written,
1500 rows or 0.15 s of wall time, whichever comes first; a failure the master reports (an FMU's
fmi2Error, a loop that does not converge, a timeout, Ctrl-C) closes the recorder, which waits
for the thread: it loses nothing. Numbers are written as "%.17g" (every double round-trips), by
a small C formatter when a C compiler is available (the same bytes, several times faster), else
by Python. When pyarrow is installed the same chunks also go to results.parquet (every column
float64); its footer is written at close, so the Parquet file is readable once the run has
ended, failed or not; the CSV is the copy a crash leaves.
"""
from __future__ import annotations

import ctypes
import sys
import threading
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from harness import cbuild
from harness.results.background import BackgroundWriter

CSV = "results.csv"
PARQUET = "results.parquet"
#: a chunk: rows handed to the writer thread at once, and the most wall time between two
#: hand-overs (a crash loses at most three chunks, see above)
CHUNK_ROWS = 500
CHUNK_SECONDS = 0.05
#: values (rows * columns) of one Parquet row group: large enough for fast reads, small enough
#: to be written while the run goes on
PARQUET_GROUP_VALUES = 1 << 18
#: bytes one formatted number takes at most ("-1.2345678901234567e-308" and a comma)
_NUMBER_BYTES = 25

_formatter = None


def native_formatter():
    """The C row formatter (csvformat.c), or None when it cannot be built here."""
    global _formatter
    if _formatter is None:
        try:
            source = Path(__file__).with_name("csvformat.c").read_text()
            lib = ctypes.CDLL(str(cbuild.build("gridsync_csvformat", {"csvformat.c": source},
                                               flags=("-ffp-contract=off",))))
            fn = lib.csv_rows
            fn.restype = ctypes.c_int64
            fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64,
                           ctypes.c_void_p]
            _formatter = (fn, lib)
        except (cbuild.CompilerNotFound, cbuild.CompileError, OSError):
            _formatter = False
    return _formatter or None


def format_rows(times: np.ndarray, rows: np.ndarray, row_format: str,
                scratch: bytearray | None = None) -> bytes | memoryview:
    """CSV lines of `times` and the 2-D `rows`, numbers as "%.17g".

    `scratch`: a buffer the caller keeps from chunk to chunk (grown here when short); the C
    formatter then writes into it and the lines come back as a view of it, valid until the
    next call (no buffer is allocated, zero-filled and copied per chunk)."""
    native = native_formatter()
    if native is None:
        return "".join(row_format % (t, *r) for t, r in zip(times.tolist(), rows.tolist())).encode()
    times = np.ascontiguousarray(times, dtype=float)
    rows = np.ascontiguousarray(rows, dtype=float)
    n, m = rows.shape
    need = max(1, n * (m + 1) * _NUMBER_BYTES + n)
    out = scratch if scratch is not None else bytearray(need)
    if len(out) < need:
        out.extend(bytes(need - len(out)))
    address = ctypes.addressof(ctypes.c_char.from_buffer(out))
    size = native[0](times.ctypes.data, rows.ctypes.data, n, m, address)
    return memoryview(out)[:size] if scratch is not None else bytes(out[:size])


class CsvSink:
    """results.csv: the lines of each chunk written and flushed (on the writer thread)."""

    def __init__(self, path: Path, row_format: str):
        self.path = path
        self._file = None
        self._format = row_format
        self._scratch = bytearray()      # the formatted lines of a chunk, reused
        self.rows = 0                    # on disk, and the last of them
        self.last_time: float | None = None
        self.last_row: np.ndarray | None = None

    def open(self) -> None:
        self._file = open(self.path, "ab")       # after the header the recorder wrote

    def write(self, times: np.ndarray, rows: np.ndarray) -> None:
        lines = format_rows(times, rows, self._format, self._scratch)
        try:
            self._file.write(lines)
        finally:
            if isinstance(lines, memoryview):
                lines.release()          # so that the next chunk may grow the buffer
        self._file.flush()
        self.rows += len(times)
        self.last_time, self.last_row = float(times[-1]), rows[-1]

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


class ParquetSink:
    """results.parquet in row groups of about PARQUET_GROUP_VALUES values; `open()` (on the
    writer thread: pyarrow's import takes 15-40 ms the first time) imports pyarrow and opens it."""

    def __init__(self, path: Path, names: Sequence[str]):
        self.path = path
        self._names = ["time", *names]
        self._writer = None
        self._parts: list[tuple[np.ndarray, np.ndarray]] = []
        self._values = 0

    def open(self):
        import pyarrow as pa
        import pyarrow.parquet as pq
        self._pa = pa
        self._schema = pa.schema([(n, pa.float64()) for n in self._names])
        # float signals do not repeat: dictionary encoding only costs (40x the time)
        self._writer = pq.ParquetWriter(self.path, self._schema, use_dictionary=False)

    def write(self, times: np.ndarray, rows: np.ndarray) -> None:
        self._parts.append((times, rows))
        self._values += rows.size + len(times)
        if self._values >= PARQUET_GROUP_VALUES:
            self._group()

    def _group(self) -> None:
        if not self._parts:
            return
        pa = self._pa
        times = np.concatenate([t for t, _ in self._parts])
        columns = np.concatenate([r for _, r in self._parts]).T
        self._parts, self._values = [], 0
        # from the buffers directly: pa.array() would import pandas to check for its types
        arrays = [pa.Array.from_buffers(pa.float64(), len(times),
                                        [None, pa.py_buffer(np.ascontiguousarray(c))])
                  for c in [times, *columns]]
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self._schema))

    def close(self) -> None:
        if self._writer is None:
            return                       # open() failed: the writer reports why
        try:
            self._group()
        finally:
            self._writer.close()


def _pyarrow_installed() -> bool:
    import importlib.util
    return importlib.util.find_spec("pyarrow") is not None


def preload_parquet() -> None:
    """Start importing pyarrow on a thread of its own, if it is installed and not imported yet.

    The import takes 15-40 ms the first time in a process; begun before a run (while its
    scenario compiles), it is done by the time the first rows reach results.parquet. Not a
    daemon thread: a process never exits in the middle of an import."""
    if "pyarrow.parquet" in sys.modules or not _pyarrow_installed():
        return
    threading.Thread(target=lambda: __import__("pyarrow.parquet"), name="gridsync-preload").start()


class CsvRecorder:
    """`open(names)`, `write(t, row)`, `write_rows(times, rows)`, `close()`: the master's
    recorder interface."""

    def __init__(self, folder: str | Path, parquet: bool = True):
        self.folder = Path(folder)
        self.path = self.folder / CSV
        self.parquet_path: Path | None = None
        self.names: list[str] = []
        self.rows = 0
        self.last_time: float | None = None
        self.last_row: np.ndarray | None = None
        self._parquet = parquet
        self._writer: BackgroundWriter | None = None
        self._csv: CsvSink | None = None
        self._parquet_target: Path | None = None
        self._times = np.zeros(0)
        self._buffer = np.zeros((0, 0))
        self._pending = 0
        self._last_flush = 0.0

    def open(self, names: Sequence[str]) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        self.names = list(names)
        with open(self.path, "wb") as f:
            f.write((",".join(["time", *self.names]) + "\n").encode())
        # repr-exact floats: 17 significant digits round-trip a double
        self._csv = CsvSink(self.path, ",".join(["%.17g"] * (len(self.names) + 1)) + "\n")
        sinks: list = [self._csv]
        self.parquet_path = self._parquet_target = None
        if self._parquet and _pyarrow_installed():
            self._parquet_target = self.path.with_name(PARQUET)
            sinks.append(ParquetSink(self._parquet_target, self.names))
        self._writer = BackgroundWriter(sinks)
        self._times = np.zeros(CHUNK_ROWS)
        self._buffer = np.zeros((CHUNK_ROWS, len(self.names)))
        self._pending = 0
        self._last_flush = time.monotonic()

    def write(self, t: float, row) -> None:
        """One row (copied: the caller may reuse `row`); to the writer within one chunk."""
        k = self._pending
        self._times[k] = t
        self._buffer[k] = row
        self._pending = k + 1
        self.rows += 1
        self.last_time = float(t)
        if self._pending == CHUNK_ROWS or time.monotonic() - self._last_flush >= CHUNK_SECONDS:
            self.flush()

    def write_rows(self, times: np.ndarray, rows: np.ndarray) -> None:
        """A chunk of rows (``rows[i]`` at ``times[i]``), handed to the writer at once."""
        if len(times) == 0:
            return
        self.flush()
        self._put(times, rows)
        self.rows += len(times)
        self.last_time = float(times[-1])
        self.last_row = np.array(rows[-1], dtype=float)

    def flush(self) -> None:
        """The buffered rows to the writer thread."""
        if self._pending:
            n, self._pending = self._pending, 0
            self.last_row = self._buffer[n - 1].copy()
            self._put(self._times[:n], self._buffer[:n])
        self._last_flush = time.monotonic()

    def _put(self, times: np.ndarray, rows: np.ndarray) -> None:
        self._writer.put(times, rows)

    def wait_written(self) -> None:
        """Until every row handed to the writer thread is on disk (rows still buffered here are
        not: `flush()` first for those)."""
        if self._writer is not None:
            self._writer.wait()

    def close(self) -> None:
        """Every row on disk, the files closed; raises the writer's error (OSError). From here
        `rows`, `last_time` and `final_values` are those of results.csv: after a writer's error,
        the rows before it (until then they count the rows handed to the writer)."""
        if self._writer is None:
            return
        try:
            self.flush()
        finally:
            writer, self._writer = self._writer, None
            try:
                writer.close()
            finally:
                csv = self._csv
                self.rows, self.last_time, self.last_row = csv.rows, csv.last_time, csv.last_row
                self._pending = 0
        self.parquet_path = self._parquet_target

    @property
    def final_values(self) -> dict[str, float]:
        if self._pending:
            return {n: float(v) for n, v in zip(self.names, self._buffer[self._pending - 1])}
        if self.last_row is None:
            return {}
        return {n: float(v) for n, v in zip(self.names, np.asarray(self.last_row, dtype=float))}
