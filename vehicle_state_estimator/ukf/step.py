"""The numeric estimator step (template): signals in, filter state and Estimate numbers out.

Also ``ukf_step`` (the UKF core into fresh arrays, backend "numba") and
``reinitialise`` (x0, P0 and the model's ``init_point`` after a failed step).

``estimator_step`` is written once for every model and backend. ``ukf.kernel``
binds the model's functions (``step_inputs``, ``init_point``, ``slip_point``,
``pack_estimate``), its sizes and index tuples (the capitalised globals below) and
a UKF core (``ukf_core_ws``: the compiled one of ``ukf.core`` for the numba
backend, an adapter around the numpy / filterpy backend otherwise) and either
compiles it (numba) or runs it as Python (the slow reference backends).

One step: check steer/Fx, take the sensor zero errors off the steer, yaw rate and
wheel Fy (the configured ``steering_offset``, ``yaw_rate_bias`` and
``lateral_force_offsets``, plus what ``adaptation`` learnt of each where its learning
time is > 0), build u, z and the row mask (NaN rows dropped),
initialise x/P in place when ``start`` is ``START_FRESH`` (x0, P0, then the model's
``init_point``; the adaptation memory reset) or, after a long hold, ``START_RESUME``
(the motion states from x0, P0 and ``init_point``; the tyre states kept), set the
speed parameter (measured speed, or the speed state when the speed is missing),
compute the axle slip angles, observability and frozen gain rows (for a model with
a road-friction state, ``MU_STATE_INDEX`` >= 0, also mu's saturation gate and its
pull back to x0, ``models.friction_state``), scale Q's stiffness entries by the
excitation and its yaw-rate entry by the gyro's rate (``adaptation.scaled_noise``,
``adaptation.scale_yaw_rate_noise``), run the UKF with Q * dt / nominal_sample_time
and, unless it failed, write the posterior into x and P and the Estimate numbers into
``out`` (layout: ``ukf.layout``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from vehicle_state_estimator.models import friction_state as fs
from vehicle_state_estimator.models import parameters as pv
from vehicle_state_estimator.models.base import (
    SIG_FX,
    SIG_FY,
    SIG_FZ,
    SIG_SENSOR_VX,
    SIG_SENSOR_VY,
    SIG_SPEED,
    SIG_STEER,
    SIG_YAW_RATE,
)
from vehicle_state_estimator.signals import FloatArray
from vehicle_state_estimator.ukf import adaptation as ad
from vehicle_state_estimator.ukf import layout as lay
from vehicle_state_estimator.ukf.layout import (
    aux_views,
    const_views,
    mem_views,
    out_offsets,
    work_views,
)

STEP_RAN = 0
"""``estimator_step`` code: the filter step ran (see the status)."""
STEP_HOLD_INPUT = 1
"""``estimator_step`` code: a steer or Fx entry is not finite; nothing was changed."""
FAILED = 2
"""UKF status of a failed step (``health.FAILED``)."""
START_FRESH = 0
"""``start`` of a step: a fresh filter (x0, P0, ``init_point``, adaptation memory reset)."""
START_RUNNING = 1
"""``start`` of a step: the filter goes on from its state."""
START_RESUME = 2
"""``start`` of a step: the filter goes on after a long hold; a step with measurement rows
re-initialises the motion states (x0, P0, ``init_point``) and keeps the tyre states, a
prediction-only step runs as ``START_RUNNING``."""
NPAR = pv.SIZE


def start_of(initialised: bool, held: float, resume_after_hold: float) -> int:
    """The ``start`` of the next step that runs.

    Args:
        initialised: the filter has run a step since its last (re)initialisation.
        held: summed dt of the holds since the last step that used measurements, s.
        resume_after_hold: ``FilterSettings.resume_after_hold``, s (0 = never resume).
    """
    if not initialised:
        return START_FRESH
    if 0.0 < resume_after_hold < held:
        return START_RESUME
    return START_RUNNING


start_of_compiled = numba.njit(cache=True)(start_of)
"""``start_of`` for compiled callers (the batch loop); Python callers use the function."""

# --- per-model compile-time constants and functions (bound by ukf.kernel.make_kernel)
N = 1
"""State size."""
N_INPUT = 1
"""Input size."""
M_BASE = 1
"""Measurement rows without the velocity sensor."""
M_VELOCITY = 1
"""Measurement rows with the velocity sensor."""
N_STIFF = 1
"""Number of stiffness states."""
STIFF = (0,)
"""State index of each stiffness state."""
STIFF_AXLE = (0,)
"""Axle (0 front, 1 rear) of each stiffness state."""
SPEED_STATE = -1
"""State index of Vx, -1 if the model has none (a finite speed is then guaranteed)."""
MU_STATE_INDEX = -1
"""State index of the road friction mu (``*_friction`` models), -1 if the model has none."""
YAW_RATE_STATE = -1
"""State index of the yaw rate r, -1 if the model has none."""


def _slot(*args: object) -> object:
    raise NotImplementedError("bound per model by ukf.kernel.make_kernel")


step_inputs = init_point = slip_point = pack_estimate = stiffness_point = ukf_core_ws = _slot


def estimator_step(
    start: int,
    steer: FloatArray,
    fx: FloatArray,
    fy: FloatArray,
    fz: FloatArray,
    speed: float,
    yaw_rate: float,
    sensor_vx: float,
    sensor_vy: float,
    dt: float,
    consts: FloatArray,
    mem: FloatArray,
    out: FloatArray,
) -> tuple[int, int, int, int, bool]:
    """The numeric part of ``Estimator.step`` in one call (module docstring).

    ``step_on_views`` through the views of this call's buffers (``step_views``); a
    batch loop builds the views once and calls ``step_on_views`` itself.

    Returns:
        (code, status, rows used, mask bits (bit r = row r used), observable).
    """
    return step_on_views(
        start, steer, fx, fy, fz, speed, yaw_rate, sensor_vx, sensor_vy, dt, consts,
        step_views(consts, mem, out),
    )  # fmt: skip


def step_views(consts: FloatArray, mem: FloatArray, out: FloatArray) -> tuple:
    """Every view of ``consts``, ``mem`` and ``out`` a step works through (``ukf.layout``).

    Returns (``const_views``, ``mem_views``, ``aux_views``, ``work_views`` of the
    work part, (``out``, its velocity (3,), velocity covariance (3, 3), stiffness
    and stiffness variances)). They depend on the buffers and the variant only, not on a step's
    rows, so a loop over steps builds them once.
    """
    mv = consts[lay.H_MEASURE_VELOCITY] != 0.0
    mfull = M_VELOCITY if mv else M_BASE
    mem_parts = mem_views(mem, N, mfull, NPAR, N_INPUT)
    o_stiff, o_var, o_vel, o_vcov, _, _, _ = out_offsets(N, N_STIFF)
    out_parts = (
        out,
        out[o_vel : o_vel + 3],
        out[o_vcov : o_vcov + 9].reshape((3, 3)),
        out[o_stiff : o_stiff + N_STIFF],
        out[o_var : o_var + N_STIFF],
    )
    return (
        const_views(consts, N, mfull, NPAR),
        mem_parts,
        aux_views(mem, N, mfull, NPAR, N_INPUT),
        work_views(mem_parts[10], N, mfull),
        out_parts,
    )


def step_on_views(
    start: int,
    steer: FloatArray,
    fx: FloatArray,
    fy: FloatArray,
    fz: FloatArray,
    speed: float,
    yaw_rate: float,
    sensor_vx: float,
    sensor_vy: float,
    dt: float,
    consts: FloatArray,
    views: tuple,
) -> tuple[int, int, int, int, bool]:
    """``estimator_step`` through ``views`` (``step_views`` of its consts, mem, out)."""
    for i in range(4):
        if not (math.isfinite(steer[i]) and math.isfinite(fx[i])):
            return STEP_HOLD_INPUT, 0, 0, 0, False
    mv = consts[lay.H_MEASURE_VELOCITY] != 0.0
    mfull = M_VELOCITY if mv else M_BASE
    const_parts, mem_parts, aux_parts, work_parts, out_parts = views
    (_, x0, P0, params, Q, R, wm, wc, angle_x, angle_z, h_sel, lo, hi, fallback, _) = const_parts
    freeze_unobservable = consts[lay.H_FREEZE_UNOBSERVABLE] != 0.0
    slip_threshold = consts[lay.H_SLIP_THRESHOLD]
    gamma = consts[lay.H_GAMMA]
    q_scale = dt / consts[lay.H_NOMINAL_SAMPLE_TIME]
    linear_h = consts[lay.H_LINEAR_H] != 0.0
    x, P, xn, Pn, u, z, idx, p, slip, freeze, _, _ = mem_parts
    aux, Qs, Rs, sig, _ = aux_parts
    out, vel, vcov, stiff_out, stiff_scale = out_parts
    if start == START_FRESH:
        ad.aux_reset(aux, mfull)
    for i in range(4):
        sig[SIG_FX + i] = fx[i]
    ad.advance_clocks(aux, mfull, dt)
    ad.filter_loads(aux, fz, consts[lay.H_LOAD_FILTER_TIME], sig[SIG_FZ : SIG_FZ + 4])
    # sensor zero errors: the configured ones, plus what was learnt at standstill (in
    # the holds, ad.learn_standstill_bias) and what is learnt while free rolling
    aux[ad.A_STILL_DWELL] = 0.0  # moving: a standstill starts again
    aux[ad.A_STILL_HAVE_PREV] = 0.0
    yaw_bias = consts[lay.H_YAW_RATE_BIAS] + aux[ad.A_STILL_BIAS]
    steer_offset = consts[lay.H_STEER_OFFSET]
    learn_steer = consts[lay.H_STEER_OFFSET_TIME]
    learn_bias = consts[lay.H_YAW_RATE_BIAS_TIME]
    # the Fy offsets' samples take the yaw rate with every bias known so far off (the
    # one learnt while driving as of the last step), so that a gyro bias is not
    # mistaken for force offsets
    driving_bias = aux[ad.A_YAW_BIAS] if learn_bias > 0.0 else 0.0
    # the Fy zero errors: the configured ones, then what the learner finds beyond them
    fy_offset = out[lay.O_FY_OFFSET : lay.O_FY_OFFSET + 4]
    for i in range(4):
        sig[SIG_FY + i] = fy[i] - consts[lay.H_FY_OFFSET + i]
    ad.learn_lateral_force_offsets(
        aux, sig[SIG_FY : SIG_FY + 4], sig[SIG_FZ : SIG_FZ + 4], steer,
        yaw_rate - yaw_bias - driving_bias, speed, params[pv.MASS], params[pv.LF],
        params[pv.LR], dt, consts[lay.H_FY_OFFSET_TIME], fy_offset,
    )  # fmt: skip
    for i in range(4):
        sig[SIG_FY + i] -= fy_offset[i]
        fy_offset[i] += consts[lay.H_FY_OFFSET + i]
    if learn_steer > 0.0 or learn_bias > 0.0:
        t_free, dwell, ay = ad.free_rolling_time(
            aux, sig[SIG_FY : SIG_FY + 4], sig[SIG_FZ : SIG_FZ + 4], speed, dt
        )
        yaw_bias += ad.learn_yaw_rate_bias(
            aux, t_free, dwell, ay, yaw_rate - yaw_bias, speed, dt, learn_bias
        )
        steer_offset += ad.learn_steering_offset(
            aux, t_free, steer, steer_offset, speed, yaw_rate - yaw_bias,
            params[pv.LF] + params[pv.LR], learn_steer,
        )  # fmt: skip
    yaw_rate_true = yaw_rate - yaw_bias
    for i in range(4):
        sig[SIG_STEER + i] = steer[i] - steer_offset if i < 2 else steer[i]
    sig[SIG_SPEED] = speed
    sig[SIG_YAW_RATE] = yaw_rate_true
    sig[SIG_SENSOR_VX] = sensor_vx
    sig[SIG_SENSOR_VY] = sensor_vy
    step_inputs(sig, mv, u, z)
    bits = 0
    m = 0
    for r in range(mfull):
        if math.isfinite(z[r]):
            bits |= 1 << r
            idx[m] = r
            m += 1
        else:
            z[r] = 0.0
    if start == START_FRESH:
        for j in range(N):
            x[j] = x0[j]
            for k in range(N):
                P[j, k] = P0[j, k]
        init_point(x, sig, mv)
    elif start == START_RESUME and m > 0:
        # after a long hold the motion states (velocity, yaw rate, forces) are stale:
        # back to x0, P0 and init_point, with no covariance to the tyre states (the
        # stiffnesses and the states after them), which keep what they learnt;
        # ``freeze`` marks the tyre states here (it is set for the update below)
        last_tyre = STIFF[N_STIFF - 1]
        for j in range(N):
            tyre = j > last_tyre
            for k in range(N_STIFF):
                tyre = tyre or j == STIFF[k]
            freeze[j] = 1.0 if tyre else 0.0
        for j in range(N):
            if freeze[j] == 0.0:
                x[j] = x0[j]
                for k in range(N):
                    P[j, k] = P0[j, k] if freeze[k] == 0.0 else 0.0
                    P[k, j] = P[j, k]
        init_point(x, sig, mv)
    for j in range(NPAR):
        p[j] = params[j]
    p[pv.MASS] = ad.vehicle_mass(aux, fz, params[pv.MASS], dt, consts[lay.H_MASS_TIME])
    if math.isfinite(speed) or SPEED_STATE < 0:
        p[pv.SPEED] = speed
    else:
        p[pv.SPEED] = x[SPEED_STATE]
    slip_point(x, u, p, slip)
    ok0 = abs(slip[0]) > slip_threshold
    ok1 = abs(slip[1]) > slip_threshold
    observable = ok0 and ok1
    for j in range(N):
        freeze[j] = 0.0
    if freeze_unobservable:
        # frozen once the slip has stayed small for the dwell time (0: at once)
        dwell = consts[lay.H_OBS_DWELL]
        low0 = ad.low_slip_time(aux, 0, not ok0, dt) >= dwell and not ok0
        low1 = ad.low_slip_time(aux, 1, not ok1, dt) >= dwell and not ok1
        for k in range(N_STIFF):
            low = low0 if STIFF_AXLE[k] == 0 else low1
            freeze[STIFF[k]] = 1.0 if low else 0.0
    # excitation-aware stiffness adaptation and adaptive R (ukf.adaptation)
    exc_window = consts[lay.H_EXC_WINDOW]
    exc = ad.update_excitation(
        aux, steer, yaw_rate_true, p[pv.SPEED], p[pv.LF], p[pv.LR], dt, exc_window,
        consts[lay.H_EXC_REFERENCE], consts[lay.H_EXC_FILTER_TIME],
    )  # fmt: skip
    if exc_window > 0.0:
        observable = exc >= consts[lay.H_EXC_FREEZE_BELOW]
        if not observable:
            for k in range(N_STIFF):
                freeze[STIFF[k]] = 1.0
            # states after the stiffnesses (a model's road friction) adapt with them
            for j in range(STIFF[N_STIFF - 1] + 1, N):
                freeze[j] = 1.0
    # road friction (a *_friction model's mu): adapts only near the force peak
    if MU_STATE_INDEX >= 0:
        mu_i = MU_STATE_INDEX
        near = False
        if p[pv.MU_ADAPT_SATURATION] > 0.0:
            sat = fs.peak_saturation(x, slip, STIFF, STIFF_AXLE, mu_i, p[pv.TYRE_SHAPE])
            near = sat >= p[pv.MU_ADAPT_SATURATION]
            if not near:
                freeze[mu_i] = 1.0
        if p[pv.MU_REVERSION_TIME] > 0.0 and not near:
            x[mu_i] = fs.mu_next(x[mu_i], x0[mu_i], dt / p[pv.MU_REVERSION_TIME])
    adapt_time = consts[lay.H_ADAPT_R_TIME]
    ad.scaled_noise(Q, R, aux, STIFF, exc, adapt_time > 0.0, Qs, Rs)
    ad.scale_yaw_rate_noise(
        Qs, YAW_RATE_STATE, ad.gyro_interval(aux, yaw_rate_true, dt),
        consts[lay.H_NOMINAL_SAMPLE_TIME], consts[lay.H_YAW_Q_EXPONENT],
    )  # fmt: skip
    gate = consts[lay.H_GATE]
    gate_open = ad.gate_open_flags(aux, mfull, consts[lay.H_GATE_MAX_TIME])
    status, nis, used, log_det, _ = ukf_core_ws(
        x, P, u, p, dt, z, idx, m, Qs, q_scale, Rs, wm, wc, gamma, angle_x, angle_z, h_sel,
        linear_h, lo, hi, freeze, mv, fallback, work_parts, xn, Pn, gate, gate_open,
    )  # fmt: skip
    if status == FAILED:
        return STEP_RAN, status, 0, bits, observable
    gated = 0
    if gate > 0.0:
        kept = 0
        for a in range(used):
            kept |= 1 << int(idx[a])
        gated = bits & ~kept
        bits = kept
        ad.update_gate_times(aux, mfull, gated, dt)
    if adapt_time > 0.0 and used > 0:
        # the innovation y and its covariance S of this update (``layout.work_views``)
        y, S = work_parts[18], work_parts[11]
        ad.adapt_measurement_noise(
            aux, R, y, S, idx, used, adapt_time, consts[lay.H_ADAPT_R_MAX],
            consts[lay.H_ADAPT_R_COLOUR],
        )  # fmt: skip
    for j in range(N):
        x[j] = xn[j]
        for k in range(N):
            P[j, k] = Pn[j, k]
    sideslip, svar = pack_estimate(x, P, p[pv.SPEED], vel, vcov)
    out[lay.O_SIDESLIP] = sideslip
    out[lay.O_SIDESLIP_VARIANCE] = svar
    out[lay.O_NIS] = nis
    out[lay.O_LOG_DET] = log_det
    out[lay.O_EXCITATION] = exc if exc_window > 0.0 else math.nan
    out[lay.O_GATED] = float(gated)
    out[lay.O_STEER_OFFSET] = steer_offset
    out[lay.O_YAW_RATE_BIAS] = yaw_bias
    out[lay.O_MASS] = p[pv.MASS]
    stiffness_point(x, u, p, stiff_out, stiff_scale)
    for k in range(N_STIFF):
        i = STIFF[k]
        stiff_scale[k] = P[i, i] * stiff_scale[k] * stiff_scale[k]
    o_state, o_cov = out_offsets(N, N_STIFF)[4:6]
    for j in range(N):
        out[o_state + j] = x[j]
    for j in range(N):
        for k in range(N):
            out[o_cov + j * N + k] = P[j, k]
    return STEP_RAN, status, used, bits, observable


def reinitialise(consts: FloatArray, mem: FloatArray, speed: float) -> None:
    """After a failed step: x, P = x0, P0, then the model's ``init_point`` with ``speed``.

    The other signals are those of the last ``estimator_step`` (kept in ``mem``);
    ``speed`` is the speed to initialise from (the step's, or the last finite one).
    """
    mv = consts[lay.H_MEASURE_VELOCITY] != 0.0
    mfull = M_VELOCITY if mv else M_BASE
    x0, P0 = const_views(consts, N, mfull, NPAR)[1:3]
    x, P = mem_views(mem, N, mfull, NPAR, N_INPUT)[:2]
    sig = aux_views(mem, N, mfull, NPAR, N_INPUT)[3]
    for j in range(N):
        x[j] = x0[j]
        for k in range(N):
            P[j, k] = P0[j, k]
    sig[SIG_SPEED] = speed
    init_point(x, sig, mv)


def ukf_step(
    x: FloatArray,
    P: FloatArray,
    u: FloatArray,
    p: FloatArray,
    dt: float,
    z: FloatArray,
    mask: np.ndarray,
    Q: FloatArray,
    freeze: np.ndarray,
    consts: FloatArray,
    work: FloatArray,
) -> tuple[FloatArray, FloatArray, int, float, int, float]:
    """``ukf_core_ws`` into fresh x, P: returns (x, P, status, nis, used, log det S).

    Q is this step's process noise (already scaled), ``mask`` and ``freeze`` bool per
    row / state; R, the weights, flags, clamps and fallback variances are those of
    ``consts`` (``StepBuffers.consts``); ``work`` is scratch of
    ``layout.work_size``. No innovation gate. Inputs are not modified.
    Template: ``ukf_core_ws`` and the sizes bound per model.
    """
    mv = consts[lay.H_MEASURE_VELOCITY] != 0.0
    mfull = M_VELOCITY if mv else M_BASE
    (_, _, _, _, _, R, wm, wc, angle_x, angle_z, h_sel, lo, hi, fallback, _) = const_views(
        consts, N, mfull, NPAR
    )
    idx = np.empty(mfull)
    m = 0
    for r in range(mfull):
        if mask[r]:
            idx[m] = r
            m += 1
    frozen = np.empty(N)
    for j in range(N):
        frozen[j] = 1.0 if freeze[j] else 0.0
    xn = np.empty(N)
    Pn = np.empty((N, N))
    status, nis, used, log_det, which = ukf_core_ws(
        x,
        P,
        u,
        p,
        dt,
        z,
        idx,
        m,
        Q,
        1.0,
        R,
        wm,
        wc,
        consts[lay.H_GAMMA],
        angle_x,
        angle_z,
        h_sel,
        consts[lay.H_LINEAR_H] != 0.0,
        lo,
        hi,
        frozen,
        mv,
        fallback,
        work_views(work, N, mfull),
        xn,
        Pn,
        0.0,
        idx,
    )  # fmt: skip  (gate 0: gate_open, here idx, is not read)
    if status == FAILED:
        return x.copy(), which.copy(), FAILED, np.nan, 0, np.nan
    return xn, Pn, status, nis, used, log_det
