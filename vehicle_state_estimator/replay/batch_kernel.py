"""One compiled loop over all the steps of a decoded bag (``run_steps``): no Python per step.

It is ``Estimator.step`` step after step, with the pipeline's resets in between:
the same hold decisions in the same order (dt, speed, then the input check of the
kernel), the model's compiled estimator step (``ukf.kernel.make_kernel``) for the
numbers, the same re-initialisation after a failed step (the kernel's
``reinitialise``), and the Estimate numbers of held steps packed by the model's
``pack_estimate``, as the estimator packs them.

The pipeline's decisions that depend on the estimates are taken here, per run, not
reused from the decoding: a step is published when the messages allowed it
(``publishable``), the filter did not hold or fail, and the estimate is plausible
(``robustness.implausible``: |beta| <= max_sideslip, variance in [0, inf), |Vx|,
|Vy| <= max_speed, r finite; with the variances of the velocity and the
stiffnesses, and the stiffnesses finite, at a step the pipeline judges: stale
inputs, a repaired covariance or gated rows). An absurd estimate resets the filter
to (x0, P0) after its step, as the pipeline resets it.

``run_steps`` is a template: ``runner(model)`` binds the model's compiled step,
functions and sizes into a copy (``ukf.kernel.specialise``), compiled once per
model and cached on disk like the kernel itself.

Output columns of ``est`` per step: the head of the kernel's ``out`` up to the
velocity covariance (``ukf.layout``: sideslip (rad), its variance, NIS, log det S,
the k stiffnesses (N/rad), their variances, velocity (Vx, Vy, r) and its 3x3
covariance row-major); NIS and log det S are NaN where no update ran.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vehicle_state_estimator.models import ModelSpec
from vehicle_state_estimator.ukf import adaptation as ad
from vehicle_state_estimator.ukf import layout as lay
from vehicle_state_estimator.ukf.kernel import (
    make_kernel,
    model_constants,
    model_tag,
    once_per_model,
    specialise,
)
from vehicle_state_estimator.ukf.step import FAILED, STEP_HOLD_INPUT, start_of_compiled

RAN = 0
HOLD_INPUT = 1
HOLD_DT = 2
HOLD_NO_SPEED = 3
"""A model without a speed state and no finite speed measurement."""
HOLD_NO_INIT_SPEED = 4
"""A model with a speed state, not yet initialised, without a finite speed measurement."""
HOLD_SLOW = 5

O_SIDESLIP = lay.O_SIDESLIP
O_SIDESLIP_VARIANCE = lay.O_SIDESLIP_VARIANCE
O_NIS = lay.O_NIS
O_LOG_DET = lay.O_LOG_DET
O_EXCITATION = lay.O_EXCITATION
O_STEER_OFFSET = lay.O_STEER_OFFSET
O_YAW_RATE_BIAS = lay.O_YAW_RATE_BIAS
O_MASS = lay.O_MASS
O_FY_OFFSET = lay.O_FY_OFFSET
O_STIFF = lay.OUT_HEAD

# --- bound per model by ``runner``
N = 1
N_STIFF = 1
STIFF = (0,)
SPEED_STATE = -1


def _unbound(*args: object) -> Any:
    raise NotImplementedError("bound per model by batch_kernel.runner")


step_views = _unbound
step_on_views = _unbound
reinitialise = _unbound
pack_estimate = _unbound


def columns(n_stiff: int) -> int:
    """Columns of ``est``: the kernel's out head up to the velocity covariance."""
    return lay.out_offsets(1, n_stiff)[3] + 9


def _pack_row(x: np.ndarray, P: np.ndarray, speed: float, row: np.ndarray) -> None:
    """Estimate numbers of (x, P) into ``row`` (the estimator's ``_estimate``), no update."""
    o_vel = O_STIFF + 2 * N_STIFF
    vel = row[o_vel : o_vel + 3]
    vcov = row[o_vel + 3 : o_vel + 12].reshape((3, 3))
    sideslip, svar = pack_estimate(x, P, speed, vel, vcov)
    row[O_SIDESLIP] = sideslip
    row[O_SIDESLIP_VARIANCE] = svar
    row[O_NIS] = math.nan
    row[O_LOG_DET] = math.nan
    for j in range(N_STIFF):
        i = STIFF[j]
        row[O_STIFF + j] = x[i]
        row[O_STIFF + N_STIFF + j] = P[i, i]


def _absurd(row: np.ndarray, max_speed: float, max_sideslip: float, variances: bool) -> bool:
    """``robustness.implausible`` of the Estimate numbers in ``row`` (NaN fails every test)."""
    if not (abs(row[O_SIDESLIP]) <= max_sideslip and 0.0 <= row[O_SIDESLIP_VARIANCE] < math.inf):
        return True
    o_vel = O_STIFF + 2 * N_STIFF
    if not (
        abs(row[o_vel]) <= max_speed
        and abs(row[o_vel + 1]) <= max_speed
        and abs(row[o_vel + 2]) < math.inf
    ):
        return True
    if not variances:
        return False
    for i in range(3):
        if not 0.0 <= row[o_vel + 3 + 4 * i] < math.inf:
            return True
    for j in range(N_STIFF):
        if not abs(row[O_STIFF + j]) < math.inf:
            return True
        if not 0.0 <= row[O_STIFF + N_STIFF + j] < math.inf:
            return True
    return False


def _restart(x: np.ndarray, P: np.ndarray, x0: np.ndarray, P0: np.ndarray) -> None:
    """The estimator's reset: (x, P) back to the initial state and covariance."""
    for j in range(N):
        x[j] = x0[j]
        for i in range(N):
            P[j, i] = P0[j, i]


def run_steps(
    consts: np.ndarray,
    mem: np.ndarray,
    out: np.ndarray,
    x0: np.ndarray,
    P0: np.ndarray,
    measure_velocity: bool,
    min_speed: float,
    resume_after_hold: float,
    dt: np.ndarray,
    speed: np.ndarray,
    yaw_rate: np.ndarray,
    sensor_vx: np.ndarray,
    sensor_vy: np.ndarray,
    steer: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    fz: np.ndarray,
    reset_before: np.ndarray,
    publishable: np.ndarray,
    judged: np.ndarray,
    max_speed: float,
    max_sideslip: float,
    est: np.ndarray,
    code: np.ndarray,
    check: np.ndarray,
    status: np.ndarray,
    dof: np.ndarray,
    observable: np.ndarray,
    gated: np.ndarray,
    published: np.ndarray,
    absurd: np.ndarray,
) -> None:
    """Run every step (see the module docstring); outputs are filled row by row.

    Args:
        consts: the kernel's constants (``StepBuffers.consts``).
        mem: its memory, starting with the state x, P of a fresh estimator.
        out: its scratch output (``StepBuffers.new_out()``).
        x0: initial state of the settings.
        P0: initial covariance of the settings.
        measure_velocity: the variant (unused: the compiled step reads it from ``consts``).
        min_speed: the hold threshold, m/s.
        resume_after_hold: holds since the last step with measurements spanning longer
            than this (summed dt, s; 0 = never) make the next step with measurements
            re-initialise the motion states (``ukf.step.START_RESUME``).
        dt: ``StepArrays.dt``, s.
        speed: ``StepArrays.speed``, m/s.
        yaw_rate: ``StepArrays.yaw_rate``, rad/s.
        sensor_vx: ``StepArrays.sensor_vx``, m/s.
        sensor_vy: ``StepArrays.sensor_vy``, m/s.
        steer: ``StepArrays.steer`` (steps, 4), rad.
        fx: ``StepArrays.fx`` (steps, 4), N.
        fy: ``StepArrays.fy`` (steps, 4), N.
        fz: ``StepArrays.fz`` (steps, 4), N (the load-aware models read it).
        reset_before: the pipeline resets the estimator before these steps (for its
            message and timing checks; not its resets after absurd estimates).
        publishable: the messages let the pipeline publish this step.
        judged: the pipeline judges this step whatever the filter did (stale inputs).
        max_speed: the plausibility limit of |Vx|, |Vy|, m/s.
        max_sideslip: the plausibility limit of |beta|, rad.
        est: (steps, ``columns``) Estimate numbers.
        code: RAN or the HOLD_* reason of each step.
        check: the speed compared with min_speed (HOLD_SLOW), m/s.
        status: UKF health status (0 ok, 1 repaired, 2 failed: reset) of run steps.
        dof: measurement rows used (0 when held or reset).
        observable: stiffness observability of run steps.
        gated: bits of the rows the innovation gate refused (bit r = row r).
        published: the pipeline publishes the step's estimate.
        absurd: the estimate was absurd (not published; the filter restarts after it).
    """
    x = mem[0:N]
    P = mem[N : N + N * N].reshape((N, N))
    width = est.shape[1]
    views = step_views(consts, mem, out)  # once: the step's views of consts, mem and out
    aux = views[2][0]
    bias, standstill_time = consts[lay.H_YAW_RATE_BIAS], consts[lay.H_STANDSTILL_BIAS_TIME]
    initialised = False
    held = 0.0  # summed dt of the holds since the last step that used measurements, s
    last_speed = math.nan
    for k in range(dt.shape[0]):
        if reset_before[k]:
            _restart(x, P, x0, P0)
            initialised = False
            held = 0.0
        dtk = dt[k]
        sp = speed[k]
        c = RAN
        check[k] = math.nan
        status[k] = 0
        dof[k] = 0
        observable[k] = False
        gated[k] = 0
        published[k] = False
        absurd[k] = False
        if not (math.isfinite(dtk) and dtk > 0.0):
            c = HOLD_DT
        else:
            tested = sp
            if not math.isfinite(sp):
                if SPEED_STATE < 0:
                    c = HOLD_NO_SPEED
                elif initialised:
                    tested = x[max(SPEED_STATE, 0)]
                else:
                    c = HOLD_NO_INIT_SPEED
            if c == RAN and not tested >= min_speed:
                c = HOLD_SLOW
                check[k] = tested
            if c != RAN:
                for i in range(4):
                    if not (math.isfinite(steer[k, i]) and math.isfinite(fx[k, i])):
                        c = HOLD_INPUT
            if c == HOLD_SLOW:
                ad.learn_standstill_bias(
                    aux, yaw_rate[k] - bias, sp, fy[k], fz[k], dtk, standstill_time
                )
        if c == RAN:
            start = start_of_compiled(initialised, held, resume_after_hold)
            result, st, used, _, obs = step_on_views(
                start, steer[k], fx[k], fy[k], fz[k], sp, yaw_rate[k], sensor_vx[k],
                sensor_vy[k], dtk, consts, views,
            )  # fmt: skip
            if result == STEP_HOLD_INPUT:
                c = HOLD_INPUT
            else:
                initialised = True
                if used > 0 or st == FAILED:  # a prediction-only step resumes nothing
                    held = 0.0
                status[k] = st
                observable[k] = obs
                if st == FAILED:
                    p_speed = sp if math.isfinite(sp) else x[max(SPEED_STATE, 0)]
                    reinitialise(consts, mem, sp if math.isfinite(sp) else last_speed)
                    if math.isfinite(sp):
                        last_speed = sp
                    _pack_row(x, P, p_speed, est[k])
                else:
                    if math.isfinite(sp):
                        last_speed = sp
                    for j in range(width):
                        est[k, j] = out[j]
                    dof[k] = used
                    gated[k] = np.int64(out[lay.O_GATED])
        code[k] = c
        if c != RAN:
            if math.isfinite(dtk) and dtk > 0.0:
                held += dtk
            _pack_row(x, P, sp if math.isfinite(sp) else last_speed, est[k])
        elif publishable[k] and status[k] != FAILED:
            row = est[k]
            variances = judged[k] or status[k] != 0 or gated[k] != 0
            if _absurd(row, max_speed, max_sideslip, variances):
                absurd[k] = True
                _restart(x, P, x0, P0)
                initialised = False
                held = 0.0
            else:
                published[k] = True


def hold_reason(code: int, dt: float, check: float, settings: Any, model: Any) -> str:
    """The estimator's hold_reason text of a ``batch_kernel`` hold code."""
    if code == HOLD_INPUT:
        return "non-finite input (steer or fx)"
    if code == HOLD_DT:
        return f"dt must be finite and > 0, got {dt!r}"
    if code == HOLD_NO_SPEED:
        return f"no finite speed measurement ({model.name} model needs Vx)"
    if code == HOLD_NO_INIT_SPEED:
        return "no finite speed measurement to initialise Vx"
    return f"speed {check:.3f} m/s below min_speed {settings.min_speed} m/s"


@once_per_model
def runner(model: ModelSpec) -> Any:
    """``run_steps`` compiled for ``model`` (once per model; numba's disk cache keeps it)."""
    kernel = make_kernel(model)
    bind = {
        **model_constants(model),
        "step_views": kernel.step_views,
        "step_on_views": kernel.step_on_views,
        "reinitialise": kernel.reinitialise,
    }
    tag = model_tag(model)
    pack = specialise(_pack_row, tag, **bind)
    absurd = specialise(_absurd, tag, **bind)
    restart = specialise(_restart, tag, **bind)
    return specialise(run_steps, tag, _pack_row=pack, _absurd=absurd, _restart=restart, **bind)
