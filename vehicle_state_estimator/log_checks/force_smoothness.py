"""Whether a log's wheel forces are smooth from one step to the next (low-passed).

Load-sensing bearings measure the tyre forces with noise that is white at the log's
rate, while forces a logger derives from low-passed accelerations change little from
one step to the next. The lag-1 correlation of a force's increments tells the two
apart with no filter and no truth: for a smooth signal plus white noise e,

    corr(dF_k, dF_(k-1)) -> corr(e_k - e_(k-1), e_(k-1) - e_(k-2)) = -1/2,

while a low-passed signal's increments are themselves smooth (correlation towards
+1). The simulator's bearing forces give -0.31 to -0.52 at 100 Hz and 1 kHz, with the
configured noise and with ten times it; its derived forces (a 10 Hz 2nd-order
Butterworth) give +0.44 at 100 Hz and +0.65 at 1 kHz. The median over the four
wheels' Fy is compared with ``SMOOTH_ABOVE``, halfway between.

``vse-tune`` uses it to decide whether the innovation likelihood may search the
process noise (``tune.space.for_low_passed_forces``): it may not for smooth forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

SMOOTH_ABOVE = 0.0
"""Lag-1 correlation of the force increments above which the forces count as smooth."""
MIN_INCREMENTS = 50
"""Fewest increments of a wheel's Fy for a correlation."""


@dataclass(frozen=True)
class ForceSmoothness:
    """The lag-1 correlation of the wheel forces' increments.

    Attributes:
        correlation: median over the wheels with enough samples (NaN: none).
        smooth: correlation > ``SMOOTH_ABOVE`` (forces low-passed, e.g. derived from
            accelerations); False also when it cannot be measured.
    """

    correlation: float
    smooth: bool

    def report(self) -> dict[str, Any]:
        """The report entry (strict JSON: None for NaN)."""
        value = self.correlation if math.isfinite(self.correlation) else None
        return {"increment_correlation": value, "smooth": self.smooth}


def increment_correlation(force: np.ndarray) -> float:
    """corr(dF_k, dF_(k-1)) over one force's finite samples in order (NaN: too few).

    Steps without a new force message (NaN: a force rate below the step rate, a
    dropout) are left out, so the increments are those between the force's samples.
    """
    f = np.asarray(force, dtype=float)
    d = np.diff(f[np.isfinite(f)])
    if d.size - 1 < MIN_INCREMENTS:
        return math.nan
    a, b = d[1:], d[:-1]
    mean = 0.5 * (a.mean() + b.mean())
    a, b = a - mean, b - mean
    power = math.sqrt(float(np.dot(a, a)) * float(np.dot(b, b)))
    return float(np.dot(a, b)) / power if power > 0.0 else math.nan


def _of_median(values: list[float]) -> ForceSmoothness:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return ForceSmoothness(math.nan, False)
    median = float(np.median(finite))
    return ForceSmoothness(median, median > SMOOTH_ABOVE)


def measure_force_smoothness(fy: np.ndarray) -> ForceSmoothness:
    """``ForceSmoothness`` of (n, 4) wheel-frame Fy, N (module docstring)."""
    return _of_median([increment_correlation(fy[:, i]) for i in range(fy.shape[1])])


def combined(measured: list[ForceSmoothness]) -> ForceSmoothness:
    """Several logs' smoothness as one: the median correlation of those measured."""
    return _of_median([m.correlation for m in measured])
