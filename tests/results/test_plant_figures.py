"""Figures of a plant: the overview stays one readable page, per-converter figures by choice."""
from __future__ import annotations

import warnings

import matplotlib.image
import numpy as np
import pandas as pd
import pytest

from harness.results import figures as fig

N = 40


@pytest.fixture(scope="module")
def plant_frame() -> pd.DataFrame:
    t = np.round(np.arange(0.0, 1.0 + 1e-9, 2e-3), 10)
    fault = (t >= 0.2) & (t < 0.7)
    cols = {"time": t, "grid.u_re": np.where(fault, 0.2, 1.0), "grid.u_im": np.zeros_like(t)}
    for k in range(1, N + 1):
        slip = 0.2 * k * fault                         # Hz: converter k slips at 0.2 k Hz
        cols[f"T{k}.f_pll"] = 50.0 - slip
        cols[f"T{k}.u_q"] = np.where(fault, -0.1 * np.sin(2 * np.pi * slip * t), 0.0)
        cols[f"T{k}.u_mag"] = np.where(fault, 0.2 + 0.001 * k, 1.0)
        cols[f"T{k}.delta"] = 2 * np.pi * np.cumsum(-slip) * 2e-3
    return pd.DataFrame(cols)


def names() -> list[str]:
    return [f"T{k}" for k in range(1, N + 1)]


def test_worst_few_by_default_and_a_single_overview(plant_frame, tmp_path):
    ranking = list(reversed(names()))                   # the analysis' order: worst first
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # no layout warnings, no legend overflow
        files = fig.figures(plant_frame, names(), tmp_path, "plant", (0.2, 0.7), ranking=ranking)
    assert [f.name for f in files] == ["T38.png", "T39.png", "T40.png", "overview.png"]
    image = matplotlib.image.imread(tmp_path / "overview.png")
    # 9 x 9.5 in at 110 dpi: one page whatever N (the old overview grew a legend per converter)
    assert image.shape[:2] == (round(9.5 * 110), round(9 * 110))


def test_all_and_none(plant_frame, tmp_path):
    files = fig.figures(plant_frame, names(), tmp_path / "all", "plant", (0.2, 0.7), which="all")
    assert len(files) == N + 1
    files = fig.figures(plant_frame, names(), tmp_path / "none", which="none")
    assert [f.name for f in files] == ["overview.png"]


def test_envelope_and_strip_show_the_data(plant_frame, tmp_path):
    # the strip's colour scale is the 99th percentile of |f_pll - f_grid|: the fastest slip
    # (0.2 N Hz) is in the top percent, so the limit lies between the two fastest converters
    import matplotlib.pyplot as plt

    captured = {}
    real = plt.Figure.colorbar

    def spy(self, mappable, *a, **k):
        captured["clim"] = mappable.get_clim()
        captured["shape"] = mappable.get_array().shape
        return real(self, mappable, *a, **k)

    plt.Figure.colorbar = spy
    try:
        fig.plant_overview_figure(plant_frame, names(), tmp_path / "o.png", "p", (0.2, 0.7),
                                  highlight=["T40"])
    finally:
        plt.Figure.colorbar = real
    lo, hi = captured["clim"]
    assert lo == -hi and 0.2 * (N - 1) <= hi <= 0.2 * N
    assert captured["shape"] == (N, len(plant_frame))   # converters x (undecimated) time


def test_overview_carries_the_plant_notes_under_its_title(plant_frame, tmp_path):
    # the counts the analysis gives are the ones the figure shows, word for word
    import matplotlib.pyplot as plt

    notes = ["fault: 10 synchronized, 30 loss of synchronism", "after clearance: 40 synchronized",
             "plant equilibrium in the fault: none without compensation"]
    captured = {}
    real = plt.Figure.suptitle

    def spy(self, text, *a, **k):
        captured["title"] = text
        return real(self, text, *a, **k)

    plt.Figure.suptitle = spy
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            fig.figures(plant_frame, names(), tmp_path, "plant", (0.2, 0.7), which="none",
                        notes=notes)
    finally:
        plt.Figure.suptitle = real
    assert captured["title"].splitlines() == ["plant", *notes]
    image = matplotlib.image.imread(tmp_path / "overview.png")
    assert image.shape[:2] == (round(9.5 * 110), round(9 * 110))


def test_a_diverged_run_draws_without_warnings(plant_frame, tmp_path):
    # every converter NaN from t = 0.8 s on (a run that diverged there, its rows kept): the
    # envelope has a gap there, and no "All-NaN slice" warning reaches the user
    df = plant_frame.copy()
    late = df["time"] >= 0.8
    for col in df.columns:
        if col.startswith("T"):
            df.loc[late, col] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = fig.plant_overview_figure(df, names(), tmp_path / "o.png", "p", (0.2, 0.7))
    assert out.exists()
