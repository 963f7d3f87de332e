"""Results on disk: streamed CSV, Parquet at close, summary.json, figures."""
import json
import math

import numpy as np
import pandas as pd
import pytest

from harness.results.figures import figures, sweep_figure
from harness.results.summary import write_summary
from harness.results.writer import CsvRecorder


def test_rows_are_handed_to_the_writer_in_chunks(tmp_path, monkeypatch):
    """Rows go to the writer thread in chunks of CHUNK_ROWS rows or CHUNK_SECONDS of wall time
    (what a crash can lose on top of the two chunks the writer holds: tests/results/test_background.py)."""
    from harness.results import writer
    clock = [0.0]
    monkeypatch.setattr(writer.time, "monotonic", lambda: clock[0])
    rec = CsvRecorder(tmp_path)
    rec.open(["a.x", "b.y"])
    row = np.zeros(2)

    def lines():
        rec.wait_written()
        return (tmp_path / "results.csv").read_text().splitlines()
    for k in range(3):
        row[:] = (k, 0.1 * k)                  # the master reuses one buffer
        rec.write(k * 1e-3, row)
    assert lines() == ["time,a.x,b.y"]          # buffered: less than a chunk, no time passed
    assert rec.final_values == {"a.x": 2.0, "b.y": pytest.approx(0.2)}
    clock[0] = writer.CHUNK_SECONDS             # the chunk's wall time is up: the next row flushes
    row[:] = (3, 0.3)
    rec.write(3e-3, row)
    assert len(lines()) == 5
    for k in range(4, 4 + writer.CHUNK_ROWS):   # a full chunk goes without waiting
        row[:] = (k, 0.1 * k)
        rec.write(k * 1e-3, row)
    assert len(lines()) == 1 + 4 + writer.CHUNK_ROWS
    rec.write_rows(np.array([5.0, 6.0]), np.array([[1.0, 2.0], [3.0, 4.0]]))
    assert lines()[-1] == "6,3,4" and rec.rows == 6 + writer.CHUNK_ROWS
    rec.close()
    df = pd.read_csv(tmp_path / "results.csv")
    np.testing.assert_array_equal(df["b.y"][:3], [0.0, 0.1, 0.2])   # %.17g round-trips doubles
    # the Parquet columns are float64 throughout (read_csv makes integral columns int64)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "results.parquet"), df,
                                  check_dtype=False)
    assert set(pd.read_parquet(tmp_path / "results.parquet").dtypes) == {np.dtype(float)}


def test_exact_round_trip_of_doubles(tmp_path):
    values = np.array([math.pi, -1e-300, 1 / 3, 2.0 ** -1074, 1e308])
    rec = CsvRecorder(tmp_path, parquet=False)
    rec.open([f"v{i}" for i in range(len(values))])
    rec.write(0.1, values)
    rec.close()
    row = (tmp_path / "results.csv").read_text().splitlines()[1].split(",")
    np.testing.assert_array_equal([float(v) for v in row[1:]], values)
    assert not (tmp_path / "results.parquet").exists()


def test_summary_is_plain_json(tmp_path):
    path = write_summary(tmp_path, z=1 + 2j, p=tmp_path / "x", bad=float("nan"),
                         n=np.float64(2.5), t=(1, 2))
    data = json.loads(path.read_text())
    assert data == {"z": [1.0, 2.0], "p": (tmp_path / "x").as_posix(), "bad": None, "n": 2.5,
                    "t": [1, 2]}


def test_figures_are_written(tmp_path):
    t = np.linspace(0, 1, 200)
    df = pd.DataFrame({"time": t, "vsc1.u_mag": 1 + 0 * t, "vsc1.u_q": np.sin(t),
                       "vsc1.f_pll": 50 + t, "vsc1.i_d": t, "vsc1.i_q": -t,
                       "vsc1.a_hat": 0.1 + 0 * t, "vsc1.ffc_on": (t > 0.5) * 1.0,
                       "grid.u_re": 1 + 0 * t, "grid.u_im": 0 * t})
    files = figures(df, ["vsc1"], tmp_path / "fig", "test", (0.2, 0.7))
    assert [f.name for f in files] == ["vsc1.png", "overview.png"]
    assert all(f.stat().st_size > 5_000 for f in files)
    p = sweep_figure([("a", df), ("b", df)], "vsc1", tmp_path / "s.png", "s", (0.2, 0.7))
    assert p.stat().st_size > 5_000
