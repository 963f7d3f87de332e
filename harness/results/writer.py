"""A recorder that streams rows to CSV in chunks while the master runs.

Rows are written in chunks: `write(t, row)` buffers a row and the buffer goes to disk (written
and flushed) when it holds `CHUNK_ROWS` rows or `CHUNK_SECONDS` s of wall time have passed
since the last write to disk; `write_rows(times, rows)` (the native executor's chunks) goes to
disk at once. So a run that dies part way (even a crash of the process) loses at most the rows
of one chunk: 1000 rows or 0.1 s of wall time, whichever comes first; a failure the master
reports (an FMU's fmi2Error, a loop that does not converge, Ctrl-C) closes the recorder and
loses nothing. Numbers are written as "%.17g" (every double round-trips), by a small C
formatter when a C compiler is available (the same bytes, several times faster), else by Python.
When pyarrow is importable the same chunks also go to results.parquet (every column float64,
row groups of about `PARQUET_GROUP_VALUES` values); its footer is written at close, so the
Parquet file is readable once the run has ended, failed or not; the CSV is the copy a crash leaves.
"""
from __future__ import annotations

import ctypes
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from harness import cbuild

CSV = "results.csv"
PARQUET = "results.parquet"
#: the most rows a crash can lose: one chunk
CHUNK_ROWS = 1000
CHUNK_SECONDS = 0.1
#: values (rows * columns) buffered for one Parquet row group
PARQUET_GROUP_VALUES = 1 << 22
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
        self._file = None
        self._format = ""
        self._times = np.zeros(0)
        self._buffer = np.zeros((0, 0))
        self._pending = 0
        self._last_flush = 0.0
        self._pq = None                 # (pyarrow, pyarrow.parquet, writer) while open
        self._pq_parts: list[tuple[np.ndarray, np.ndarray]] = []
        self._pq_values = 0
        self._scratch = bytearray()      # the formatted lines of a chunk, reused

    def open(self, names: Sequence[str]) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        self.names = list(names)
        self._file = open(self.path, "wb")
        self._file.write((",".join(["time", *self.names]) + "\n").encode())
        self._file.flush()
        # repr-exact floats: 17 significant digits round-trip a double
        self._format = ",".join(["%.17g"] * (len(self.names) + 1)) + "\n"
        self._times = np.zeros(CHUNK_ROWS)
        self._buffer = np.zeros((CHUNK_ROWS, len(self.names)))
        self._pending = 0
        self._last_flush = time.monotonic()
        self._pq = None
        self.parquet_path = None
        if self._parquet:
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:
                pass
            else:
                schema = pa.schema([(n, pa.float64()) for n in ["time", *self.names]])
                target = self.path.with_name(PARQUET)
                # float signals do not repeat: dictionary encoding only costs (40x the time)
                self._pq = (pa, pq.ParquetWriter(target, schema, use_dictionary=False), schema,
                            target)

    def write(self, t: float, row) -> None:
        """One row (copied: the caller may reuse `row`); on disk within one chunk."""
        k = self._pending
        self._times[k] = t
        self._buffer[k] = row
        self._pending = k + 1
        self.rows += 1
        self.last_time = float(t)
        if self._pending == CHUNK_ROWS or time.monotonic() - self._last_flush >= CHUNK_SECONDS:
            self.flush()

    def write_rows(self, times: np.ndarray, rows: np.ndarray) -> None:
        """A chunk of rows (``rows[i]`` at ``times[i]``), written to disk at once."""
        if len(times) == 0:
            return
        self.flush()
        self._write(np.asarray(times), np.asarray(rows))
        self.rows += len(times)
        self.last_time = float(times[-1])
        self.last_row = np.array(rows[-1], dtype=float)

    def flush(self) -> None:
        """The buffered rows to disk."""
        if self._pending:
            n, self._pending = self._pending, 0
            self.last_row = self._buffer[n - 1].copy()
            self._write(self._times[:n], self._buffer[:n])
        self._last_flush = time.monotonic()

    def _write(self, times: np.ndarray, rows: np.ndarray) -> None:
        lines = format_rows(times, rows, self._format, self._scratch)
        try:
            self._file.write(lines)
        finally:
            if isinstance(lines, memoryview):
                lines.release()          # so that the next chunk may grow the buffer
        self._file.flush()
        if self._pq is not None:
            self._pq_parts.append((np.array(times, dtype=float), np.array(rows, dtype=float)))
            self._pq_values += rows.size + len(times)
            if self._pq_values >= PARQUET_GROUP_VALUES:
                self._parquet_group()

    def _parquet_group(self) -> None:
        if not self._pq_parts:
            return
        pa, writer, schema, _ = self._pq
        times = np.concatenate([t for t, _ in self._pq_parts])
        columns = np.concatenate([r for _, r in self._pq_parts]).T
        self._pq_parts, self._pq_values = [], 0
        # from the buffers directly: pa.array() would import pandas to check for its types
        arrays = [pa.Array.from_buffers(pa.float64(), len(times),
                                        [None, pa.py_buffer(np.ascontiguousarray(c))])
                  for c in [times, *columns]]
        writer.write_table(pa.Table.from_arrays(arrays, schema=schema))

    def close(self) -> None:
        if self._file is None:
            return
        try:
            self.flush()
        finally:
            self._file.close()
            self._file = None
            if self._pq is not None:
                try:
                    self._parquet_group()
                finally:
                    writer, target = self._pq[1], self._pq[3]
                    self._pq = None
                    writer.close()
                self.parquet_path = target

    @property
    def final_values(self) -> dict[str, float]:
        if self._pending:
            return {n: float(v) for n, v in zip(self.names, self._buffer[self._pending - 1])}
        if self.last_row is None:
            return {}
        return {n: float(v) for n, v in zip(self.names, np.asarray(self.last_row, dtype=float))}

