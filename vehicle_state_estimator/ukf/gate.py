"""The per-row chi-square innovation gate of the UKF update (numba), ``gate_rows``."""

from __future__ import annotations

import numba

from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf.health import wrap_angle_scalar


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
) -> int:
    """Chi-square gate per row (1 degree of freedom): drop rows with y_r^2 > gate^2 S_rr.

    y_r = z_r - zp_r (wrapped for angle rows) and S_rr its predicted variance (R
    included). A row with ``gate_open[r]`` != 0 is kept whatever its innovation, and
    ``gate_open[r]`` is set to 2.0 when it was outside the gate. The
    kept rows are compacted in place into the leading entries of ``idx``, ``zp``,
    S (m' x m' block) and Pxz (its first m' columns). Reading in increasing order and
    writing at the same or a lower offset (kept[a2] >= a2) keeps it in place.

    Returns:
        m', the number of rows kept.
    """
    kept = 0  # bit a: row position a is kept (m <= 64 rows)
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
            kept |= 1 << a
            keep += 1
    if keep == m:
        return m
    a2 = 0
    for a in range(m):
        if not kept >> a & 1:
            continue
        b2 = 0
        for b in range(m):
            if kept >> b & 1:
                S[a2, b2] = S[a, b]
                b2 += 1
        for j in range(Pxz.shape[0]):
            Pxz[j, a2] = Pxz[j, a]
        zp[a2] = zp[a]
        idx[a2] = idx[a]
        a2 += 1
    return keep
