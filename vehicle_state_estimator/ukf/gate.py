"""The per-row chi-square innovation gate of the UKF update (numba), ``gate_rows``."""

from __future__ import annotations

import numba
import numpy as np

from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf.health import wrap_angle_scalar
from vehicle_state_estimator.ukf.layout import work_views


@numba.njit(cache=True)
def gate_rows(
    z: FloatArray,
    idx: FloatArray,
    m: int,
    zp: FloatArray,
    S: FloatArray,
    Pxz: FloatArray,
    angle_z: FloatArray,
    wrap_z: bool,
    gate: float,
    gate_open: FloatArray,
    work: FloatArray,
    n: int,
    mfull: int,
) -> int:
    """Chi-square gate per row (1 degree of freedom): drop rows with y_r^2 > gate^2 S_rr.

    y_r = z_r - zp_r (wrapped for angle rows) and S_rr its predicted variance (R
    included). A row with ``gate_open[r]`` != 0 is kept whatever its innovation, and
    ``gate_open[r]`` is set to 2.0 when it was outside the gate. The
    kept rows are compacted in place: ``idx``, ``zp`` and, re-laid for the smaller
    row count m' (the layout of ``work_views(work, n, m', mfull)``), S and Pxz. Reading
    in increasing order and writing at the same or a lower offset (kept[a2] >= a2)
    keeps it in place.

    Returns:
        m', the number of rows kept.
    """
    kept = np.empty(m, dtype=np.int64)  # position a of each kept row, increasing
    keep = 0
    for a in range(m):
        r = int(idx[a])
        y = z[r] - zp[a]
        if wrap_z and angle_z[r] != 0.0:
            y = wrap_angle_scalar(y)
        inside = y * y <= gate * gate * S[a, a]
        if gate_open[r] != 0.0 and not inside:
            gate_open[r] = 2.0  # taken although outside the gate (the caller keeps it open)
        if inside or gate_open[r] != 0.0:
            kept[keep] = a
            keep += 1
    if keep == m:
        return m
    new = work_views(work, n, keep, mfull)
    S2, Pxz2 = new[11], new[13]
    for a2 in range(keep):
        for b2 in range(keep):
            S2[a2, b2] = S[kept[a2], kept[b2]]
    for j in range(n):
        for a2 in range(keep):
            Pxz2[j, a2] = Pxz[j, kept[a2]]
    for a2 in range(keep):
        zp[a2] = zp[kept[a2]]
        idx[a2] = idx[kept[a2]]
    return keep
