"""Numerical health of a run: a non-finite value stops it, naming the variable and the time.

One small function shared by every run loop (the Python one here, a native one), so that they
detect alike and say the same thing.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from harness.master.errors import MasterError

_ONES: dict[int, np.ndarray] = {}
ADVICE = ("often a numerical instability of the step: try a smaller simulation.step or the "
          "FMU's maxInternalStep")


class NonFiniteError(MasterError):
    """A variable of the run became NaN or infinite."""

    def __init__(self, label: str, value: float, time: float):
        self.label, self.value, self.time = label, value, time
        super().__init__(message(label, value, time))


def message(label: str, value: float, time: float) -> str:
    return f"{label} = {value!r} at t = {time:.9g} s: a non-finite value ({ADVICE})"


def check_finite(values: np.ndarray, labels: Sequence[str], time: float) -> None:
    """Raise `NonFiniteError` for the first entry of `values` that is NaN or infinite.

    `labels[i]` names entry i (``instance.variable``). Allocation-free when all is well: the
    sum of the values, taken as a dot product with ones (about twice as fast as numpy's sum on
    a few dozen values), is finite unless one of them is not (or it overflows, checked below).
    """
    n = len(values)
    ones = _ONES.get(n)
    if ones is None:
        ones = _ONES[n] = np.ones(n)
    if math.isfinite(values.dot(ones)):
        return
    bad = np.flatnonzero(~np.isfinite(values))
    if len(bad):
        i = int(bad[0])
        raise NonFiniteError(labels[i], float(values[i]), time)
