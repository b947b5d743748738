"""Excitation-aware stiffness adaptation, load filtering and adaptive R (numba).

Three pieces of per-step memory-keeping the estimator step (``ukf.step``) runs
around the UKF core, all off unless their setting is > 0:

Excitation (``FilterSettings.excitation_window`` W > 0, s). In steady cornering and
in straight driving the measured forces cannot tell the stiffness from the
sideslip (SPEC limitations 1 and 2); what separates them is *variation* of the
slip. The monitor low-passes (time constant ``excitation_filter_time``) the two
kinematic axle slips, the slip angles the axles would have at zero sideslip,

    kf = (d_FL + d_FR)/2 - lf r / Vx,     kr = (d_RL + d_RR)/2 + lr r / Vx   (rad),

built from the measured steer, yaw rate and speed only (not from the forces, so
force noise does not fake excitation). Every 10 ms it stores them in a ring over
the last W seconds; the excitation is

    e = min(max(range(kf) - floor_f, range(kr) - floor_r, 0) / excitation_reference, 1),

range = max - min over the window and floor = ``NOISE_FLOOR_SIGMAS`` standard
deviations of the low-passed measurement noise (sigma^2 g / (2 - g), g the low-pass
gain per sample and sigma^2 the raw slip's noise variance, estimated online as half
the mean squared difference of consecutive samples): what noise alone would span, so
that e does not depend on the sensor rate or noise (a 100 Hz log low-passes ten times
fewer samples per second than a 1 kHz one). Time advances on every step, sub-steps
without a yaw rate included, and the low-pass gain of a sample spans the time since
the previous one. e = 0 until the low-pass has settled and one full window has been
seen (W + 5 ``excitation_filter_time`` after the first step).
The stiffness process noise is scaled by e (so it is 0 in steady state) and, when
e < ``excitation_freeze_below``, the Kalman-gain rows of the stiffness states are
zeroed: the stiffness keeps what the last transient taught it.

Load filter (``load_filter_time`` > 0, s): the measured Fz that the load-aware
models read is low-passed, Fz_f += min(t/tau, 1) (Fz - Fz_f) per wheel, t the time
since the wheel's previous load (a missing wheel keeps its last value).

Yaw-rate process noise and the gyro rate (``yaw_rate_noise_interval_exponent`` k > 0):
the yaw-rate state's process noise is scaled by (T / T0)^k, T the gyro's measured
sample interval (``gyro_interval``) and T0 ``nominal_sample_time``, so the configured
value holds for a gyro at the nominal rate. The yaw-rate random walk trades the
state's lag against the gyro noise it passes into the slip angles, and that noise
biases the stiffness low in steady cornering (errors in the regressor of Fy = C
alpha): measured on the tuning car, 1 kHz logs do best with a third of the random
walk that 100 Hz logs need (docs/accuracy.md); k = 0.5 gives both from one value.

Vehicle mass (``mass_from_loads_time`` T > 0, s): the mass of the process model's
balances is the measured loads', m += g (sum Fz / 9.81 - m), g = max(t/T, 1/k), k
the samples so far and t the time since the previous one (``vehicle_mass``).

Adaptive measurement noise (``adaptive_noise_time_constant`` T > 0, s): per
measurement row r a scale s_r >= 1 of R_rr follows the innovation variance
(variance matching),

    s_r += g ((y_r^2 - (S_rr - s_r R_rr)) / R_rr - s_r),   g = max(t/T, 1/k),
    s_r clipped to [1, adaptive_noise_max_scale],

k the number of updates of the row so far (so the first steps average, as a
bias-corrected moving average, instead of starting from s = 1 and taking several T)
and t the time since the row's previous update, at most the interval before that one
and ``ADAPT_MAX_DT`` (the first update after an outage counts one sensor period),

with y the innovation and S its predicted covariance of the step; the update uses
R_rs = R_rs sqrt(s_r s_s). Force noise 10x the configured R then raises s to ~100
within a few T instead of driving the stiffness to its clamp.

Coloured measurement noise (``adaptive_noise_colour_time`` Tc > 0, s, with the
adaptive R on): forces derived from accelerations (a logger without bearings) carry
noise low-passed by the logger, correlated over tens of ms. A 1 kHz filter that takes
it for white noise of the same variance trusts ~1/(1 + 2 sum rho_k) too much of it
at the low frequencies the states live at, and the sideslip follows the noise. Per
row the normalised innovation nu_r = y_r / sqrt(S_rr) is band-passed: two low-passes
l1 += h1 (nu - l1), l2 += h2 (nu - l2), h1 = min(t/Tc, 1), h2 = min(t/(K Tc), 1)
(K = ``COLOUR_SLOW_RATIO``), b = l1 - l2. The slow low-pass takes out what the
manoeuvre itself leaves in the innovations (model error, correlated over seconds),
so only correlation over lags up to ~Tc counts. The colour factor is the band's
power over what white innovations of the same power give,

    c_r = E[b^2] / (E[nu^2] w),   w = h1/(2-h1) + h2/(2-h2) - 2 h1 h2 / (1 - (1-h1)(1-h2)),

clipped to [1, adaptive_noise_max_scale] (the means with the gain g of s_r); ~1 for
white innovations, ~1 + 2 sum rho_k (over lags up to ~Tc) for noise correlated over
less than Tc. A sample with |nu| > ``COLOUR_MAX_NU`` is not learnt from (the colour
of the noise, not of a fault: a speed stuck at zero would otherwise raise R for the
seconds after it). The update then uses s_r c_r in place of s_r
(R_rs sqrt(s_r c_r s_s c_s), and the R part of S_rr in the variance matching is
s_r c_r R_rr), so s_r keeps estimating the per-sample variance and c_r inflates it to
the noise's low-frequency level.

Steering offset (``steering_offset_learning_time`` T > 0, s): what is left of a
zero error of the measured front road-wheel angles after the configured
``steering_offset``. Where both axles carry almost no lateral force (the
low-passed ratios |sum Fy| / sum Fz of each axle below ``ZERO_FORCE_FRACTION``,
``AXLE_FORCE_FILTER_TIME``) at a speed above ``OFFSET_MIN_SPEED``, every slip angle
is ~0 whatever the stiffness, so the rear kinematics give Vy = lr r and the front
wheels point along atan(L r / Vx), L = lf + lr. Each such sample

    o = (d_FL + d_FR) / 2 - atan(L r / Vx)   (rad)

updates o_mean += (t / min(t_sum, T)) (o - o_mean), t the time the sample stands for
(since the previous force sample, at most ``ADAPT_MAX_DT``) and t_sum the time
learnt from so far: a plain mean until T has been seen, then an exponential one of
time constant T. The offset taken off is o_hat = o_mean t_sum / (t_sum + t0), t0 =
``OFFSET_PRIOR_TIME`` (a prior of zero offset worth t0 of samples). Samples with
|o| > ``OFFSET_MAX_SAMPLE`` are not learnt from. The memory is kept through holds
and reset with the rest of it (a fresh filter starts again from 0).

Yaw-rate bias (``yaw_rate_bias_learning_time`` T > 0, s): what is left of the gyro's
bias after the configured ``yaw_rate_bias``. With both axles free rolling (the test
above) the lateral acceleration is below ~0.02 g: the car drives straight or nearly so,
and in steady driving r = ay / Vx, with ay = g sum Fy / sum Fz from the same low-passed
force ratios (``free_rolling_time``). Each sample is

    b = r_lp - ay / Vx   (rad/s)

with r_lp the yaw rate low-passed like the forces (``AXLE_FORCE_FILTER_TIME``), so
that the bound ``BIAS_MAX_SAMPLE`` refuses faults, not noise. Free rolling must have
lasted ``BIAS_DWELL_TIME`` without a break, so that a lane change's zero crossing of
the low-passed forces (the forces and yaw rate far from steady) is not taken for
straight driving. The learnt bias is

    b_hat = b_mean t_sum / (t_sum + q / s_b^2)

with b_mean the time-weighted mean as for the steering offset, s_b =
``BIAS_PRIOR_SCALE`` and q the gyro's white-noise density, (rad/s)^2 s, estimated from
consecutive samples, q = E[(r_k - r_k-1)^2] / 2 dt (over ``BIAS_NOISE_TIME``): the
posterior mean of a bias with a zero-mean prior of s_b given a mean of variance q /
t_sum. A noisy 100 Hz gyro is so trusted only after a second of straight running
(0.0316 rad/s per sample: q / s_b^2 = 0.4 s), a 1 kHz one of the same noise per sample
after a tenth of that. What b_hat holds is the yaw-rate offset that makes the measured
forces and yaw rate agree in straight driving: an offset of the forces' (a lateral
accelerometer's, for derived forces) or a road's crossfall enters it as -a / Vx, which
is what the filter's lateral balance m (dVy/dt + r Vx) = sum Fy then needs. The
steering offset's samples use the yaw rate with b_hat taken off.

Lateral-force offsets (``lateral_force_offset_learning_time`` T > 0, s): each wheel's
Fy zero error (a load-sensing bearing's, N). While the car drives straight, judged
from the yaw rate and steering alone (an offset wheel must not decide it:
``learn_lateral_force_offsets``), each wheel's Fy less its share of the steady
balance of the low-passed yaw rate is a sample of its offset; the learnt offset is
the samples' time-weighted mean as above, shrunk by a prior of sd
``FORCE_OFFSET_PRIOR_SCALE`` given the samples' white-noise density. It is taken off
once ``FORCE_OFFSET_MIN_TIME`` of straight driving has been learnt from, and only
above a knee (``FORCE_OFFSET_KNEE``): a healthy car's straight-line forces of some
tens of N (the plant's camber thrust as the body sways, a wheel's toe) stay, since the
same wheel's force in a corner is not that. The steering offset's and the yaw-rate
bias's free-rolling test reads the forces with the offsets taken off.
"""

from __future__ import annotations

import math

import numba

from vehicle_state_estimator.models.load_tyre import GRAVITY
from vehicle_state_estimator.signals import FloatArray

RING = 500
"""Ring entries of the excitation window (10 ms each: windows up to 5 s)."""
RING_PERIOD = 0.01
"""Ring sample period, s."""
NOISE_FLOOR_SIGMAS = 9.0
"""Range of the low-passed slips that noise alone gives, in their noise standard deviations.

Chosen on the Ford Escort tuning runs (the test plan at 1 kHz and four 100 Hz / high-mu
runs, both noise presets) among 4, 6 and 9: 9 had the smallest sum of sideslip RMS
(4.11 deg over 32 runs against 4.52 and 4.73) with a worst case within 0.02 deg of
the best (docs/accuracy.md)."""
NOISE_TIME = 1.0
"""Time constant of the noise-variance estimate, s."""
ADAPT_MAX_DT = 0.02
"""Largest dt one step contributes to the R adaptation, s."""
GYRO_MAX_INTERVAL = 0.1
"""Longest gyro sample interval ``gyro_interval`` takes (longer: an outage), s."""

# aux memory layout (see aux_size)
A_EXC = 0
A_INDEX = 1
A_CLOCK = 2
A_ELAPSED = 3
A_LP = 4  # 2 entries
A_FZ = 6  # 4 entries
A_FZ_INIT = 10
A_LP_INIT = 11
A_PREV = 12  # 2 entries: the last raw kinematic slips
A_NOISE = 14  # 2 entries: their noise variance (half the mean squared first difference)
A_PREV_OK = 16
A_SINCE = 17  # time since the last fed step, s
A_GAIN = 18  # low-pass gain of the last fed step
A_FZ_SINCE = 19  # 4 entries: time since each wheel's last finite load, s
A_LOW_SLIP = 23  # 2 entries: time each axle's |slip| has been at or below the threshold, s
A_STEER_OFFSET = 25  # the learnt front steering offset, rad
A_STEER_OFFSET_TIME = 26  # the time it has learnt from, s
A_AXLE_RATIO = 27  # 2 entries: low-passed axle force ratios sum Fy / sum Fz, front and rear
A_AXLE_RATIO_INIT = 29  # 1 once they hold a sample
A_FORCE_SINCE = 30  # time since the last step with every wheel's Fy and Fz, s
A_STEER_OFFSET_MEAN = 31  # the mean of the offset samples, rad
A_YAW_BIAS = 32  # the learnt yaw-rate bias, rad/s
A_YAW_BIAS_TIME = 33  # the time it has learnt from, s
A_YAW_BIAS_MEAN = 34  # the mean of the bias samples, rad/s
A_FREE_TIME = 35  # time both axles have been free rolling without a break, s
A_YAW_LP = 36  # the low-passed yaw rate, rad/s
A_YAW_SINCE = 37  # time since the last finite yaw rate, s
A_YAW_LP_INIT = 38  # 1 once the low-pass holds a sample
A_YAW_PREV = 39  # the previous finite yaw rate, rad/s
A_YAW_NOISE = 40  # the yaw rate's white-noise density q, (rad/s)^2 s
A_YAW_NOISE_TIME = 41  # the time q has been estimated over, s
A_STILL = 42  # first entry of the standstill memory, which aux_reset keeps:
A_STILL_BIAS = 42  # the yaw-rate bias learnt at standstill, rad/s
A_STILL_MEAN = 43  # the mean of its samples, rad/s
A_STILL_TIME = 44  # the time it has learnt from, s
A_STILL_DWELL = 45  # the time the car has stood still without a break, s
A_STILL_SINCE = 46  # time since the last finite yaw rate at standstill, s
A_STILL_PREV = 47  # that yaw rate, rad/s
A_STILL_HAVE_PREV = 48  # 1 once this standstill has had a finite yaw rate
A_STILL_NOISE = 49  # the gyro's white-noise density at standstill, (rad/s)^2 s
A_STILL_NOISE_TIME = 50  # the time it has been estimated over, s
A_STILL_END = 51  # one past the standstill memory
A_MASS = 51  # the mass the wheels carry, sum Fz / g averaged, kg (0: no sample yet)
A_MASS_SINCE = 52  # time since the last finite load sum, s
A_MASS_COUNT = 53  # the samples averaged
A_MASS_END = 54  # one past the mass memory (aux_reset keeps A_STILL ... A_MASS_END)
A_GYRO_SINCE = 54  # time since the last finite yaw rate, s (gyro_interval)
A_GYRO_INTERVAL = 55  # the interval between the last two finite yaw rates, s (0: none yet)
A_FY_OFFSET = 56  # 4 entries: the learnt lateral-force offsets (FL FR RL RR), N
A_FY_OFFSET_MEAN = 60  # 4 entries: the means of their samples, N
A_FY_OFFSET_TIME = 64  # the time they have learnt from, s
A_FY_NOISE = 65  # 4 entries: each sample's white-noise density, N^2 s
A_FY_NOISE_TIME = 69  # the time those have been estimated over, s
A_FY_PREV = 70  # 4 entries: the previous samples, N
A_FY_HAVE_PREV = 74  # 1 once they hold a sample of this straight run
A_FY_SINCE = 75  # time since the last step with every wheel's Fy and Fz, s
A_STRAIGHT_TIME = 76  # time the car has driven straight without a break, s
A_STRAIGHT_LP = 77  # the low-passed yaw rate of the straight-driving test, rad/s
A_STRAIGHT_LP_INIT = 78  # 1 once that low-pass holds a sample
A_STRAIGHT_STEER_LP = 79  # the low-passed front road-wheel angle of that test, rad
A_STRAIGHT_SINCE = 80  # time since that test's last step with a yaw rate and a speed, s
A_RING = 81  # 2 * RING entries
A_RSCALE = A_RING + 2 * RING  # mfull entries, then mfull update counts,
# then mfull innovation-gate times (s each row has been refused), mfull gate-open flags
# mfull times since each row's last R adaptation (s) and mfull intervals before it (s),
# then the colour memory (blocks B_*: block b of row r at A_RSCALE + b * mfull + r)
B_COLOUR_FAST = 6
"""Colour memory block: the fast low-pass l1 of the normalised innovation nu_r."""
B_COLOUR_NU2 = 7
"""Colour memory block: the mean of nu_r^2."""
B_COLOUR_BAND2 = 8
"""Colour memory block: the mean of (l1 - l2)^2."""
B_COLOUR = 9
"""Colour memory block: the colour factor c_r (1 when off)."""
B_COLOUR_SLOW = 10
"""Colour memory block: the slow low-pass l2 of nu_r."""
A_RBLOCKS = 11
"""Blocks of mfull entries from A_RSCALE (``aux_size``)."""
COLOUR_SLOW_RATIO = 3.0
"""Time constant of the colour factor's slow low-pass over that of its fast one."""
COLOUR_MAX_NU = 2.0
"""Largest |normalised innovation| the colour factor learns from (larger: a fault)."""
ZERO_FORCE_FRACTION = 0.02
"""Largest low-passed |sum Fy| / sum Fz of an axle at which the steering offset is learnt.

At a normalised stiffness of 15-20 /rad it bounds the slip angle the learnt sample
assumes to be zero by ~0.07 deg; 0.01 left two of the tuning car's 100 Hz derived-force
runs with no sample at all (the accelerometer's 0.1 m/s^2 offset alone gives 0.01)."""
AXLE_FORCE_FILTER_TIME = 0.1
"""Time constant of the axle force ratios' low-pass, s."""
OFFSET_MIN_SPEED = 5.0
"""Speed below which the steering offset is not learnt, m/s."""
OFFSET_PRIOR_TIME = 0.3
"""The learnt steering offset is the samples' mean times t_sum / (t_sum + this), s: shrunk
towards 0 until a second or two has been seen (the 0.1-0.2 s of free rolling in a short
manoeuvre's run-in give a mean 0.02-0.05 deg off at 100 Hz). On the tuning car's 32
runs (lane change, step, circle, road lap; 100 Hz and 1 kHz; bearing and derived
forces) 1 s / 0.3 s: sideslip RMS sums 3.832 / 3.831 deg clean (3.848 not learnt),
4.163 / 3.965 with the front angles 0.29 deg off (7.258 not learnt)."""
OFFSET_MAX_SAMPLE = 0.05
"""Largest |steering offset sample| learnt from, rad (2.9 deg: beyond it, not a zero error)."""
BIAS_DWELL_TIME = 0.3
"""Free rolling must have lasted this long before the yaw rate is taken for its bias, s.

On the tuning car's 32 runs (lane change, step, circle, road lap; 100 Hz and 1 kHz;
bearing and derived forces; both models), clean and with the gyro 0.29 deg/s off,
0.3 / 0.5 s gave sideslip RMS sums of 3.527 / 4.208 deg clean (3.831 not learnt) and
4.038 / 5.355 with the bias (6.547 not learnt): a short manoeuvre's run-in at 100 Hz
holds only a few tenths of a second of free rolling, and with fewer straight samples
a circle's turn-in weighs more (docs/accuracy.md, Sensor zero errors)."""
BIAS_PRIOR_SCALE = 0.005
"""Standard deviation of the prior of zero bias, rad/s.

0.29 deg/s, what an uncalibrated MEMS gyro carries; not tuned. A fixed prior of 0.1 s
of samples instead cost the tuning car's clean 100 Hz circle 0.035 deg, this one 0.010
(both with the raw yaw rate as the sample, before the ay / Vx term)."""
BIAS_NOISE_TIME = 10.0
"""Time over which the yaw rate's noise density is averaged, s."""
STANDSTILL_SPEED = 0.05
"""Largest measured |Vx| of a standstill, m/s."""
STANDSTILL_DWELL = 1.0
"""The car must have stood still this long before its yaw rate is taken for the bias, s
(the stop itself, and a car creeping below the speed sensor's resolution, pass)."""
STANDSTILL_FORCE_FRACTION = 0.05
"""Largest |sum Fy| / sum Fz of an axle at which a standstill's yaw rate is learnt from
(5 %: above the bearings' noise, below a turn's ay of 0.5 m/s^2)."""
STANDSTILL_MAX_RATE = 0.2
"""Largest |yaw rate| learnt from at standstill, rad/s (11 deg/s: beyond it, the car
turns or the gyro fails; a white noise of up to ~0.05 rad/s per sample passes whole)."""
STRAIGHT_FILTER_TIME = 0.3
"""Time constant of the yaw rate's low-pass in the straight-driving test, s."""
STRAIGHT_MAX_AY = 0.05 * GRAVITY
"""Largest |low-passed r| Vx of straight driving, m/s^2 (0.05 g)."""
STRAIGHT_MAX_STEER_CHANGE = 0.001
"""Largest |front road-wheel angle - its low-pass| of straight driving, rad (0.06 deg: a
steering input moves the forces before the yaw rate)."""
STRAIGHT_DWELL_TIME = 0.3
"""Straight driving must have lasted this long before the forces are taken for offsets, s."""
FORCE_OFFSET_PRIOR_SCALE = 200.0
"""Standard deviation of the prior of zero lateral-force offset, N."""
FORCE_OFFSET_MIN_TIME = 2.0
"""Straight driving learnt from before the offsets are taken off the forces, s."""
FORCE_OFFSET_KNEE = 150.0
"""Learnt offset o taken off as o (o / K)^8 / (1 + (o / K)^8), K this, N: all of a
bearing's 300 N zero error (99.6 %), 4 % of the about 100 N of straight-line force the
tuning car's plant carried on the race lap's first straight (docs/accuracy.md)."""
FORCE_OFFSET_MAX_FRACTION = 0.3
"""Largest |offset sample| learnt from, as a fraction of the wheel's load."""
BIAS_MAX_SAMPLE = 0.035
"""Largest |bias sample| r_lp - ay / Vx learnt from, rad/s (2 deg/s: beyond it, a fault)."""


@numba.njit(cache=True)
def aux_size(mfull: int) -> int:
    """Length of the adaptation memory for ``mfull`` measurement rows."""
    return A_RSCALE + A_RBLOCKS * mfull


@numba.njit(cache=True)
def aux_reset(aux: FloatArray, mfull: int) -> None:
    """Back to the start: no excitation seen, no load filtered, every R scale 1.

    The standstill memory (``A_STILL`` ... ``A_STILL_END``) is kept: a gyro's bias
    learnt while the car stood still holds for the filter that starts afterwards; so
    is the mass the wheels carry (``A_MASS`` ... ``A_MASS_END``, ``vehicle_mass``).
    """
    for i in range(A_STILL):
        aux[i] = 0.0
    for i in range(A_MASS_END, A_RSCALE):
        aux[i] = 0.0
    for r in range(mfull):
        aux[A_RSCALE + r] = 1.0
        aux[A_RSCALE + mfull + r] = 0.0
        aux[A_RSCALE + 2 * mfull + r] = 0.0
        aux[A_RSCALE + 3 * mfull + r] = 0.0
        aux[A_RSCALE + 4 * mfull + r] = 0.0
        aux[A_RSCALE + 5 * mfull + r] = 0.0
        for b in (B_COLOUR_FAST, B_COLOUR_NU2, B_COLOUR_BAND2, B_COLOUR_SLOW):
            aux[A_RSCALE + b * mfull + r] = 0.0
        aux[A_RSCALE + B_COLOUR * mfull + r] = 1.0


def restart_learnt(
    aux: FloatArray,
    steering_offset: bool,
    yaw_rate_bias: bool,
    standstill_bias: bool,
    lateral_force_offsets: bool = False,
) -> None:
    """Forget the chosen learnt zero errors of ``aux``; the rest of the memory is kept.

    For a retune (``Estimator.retune``), which keeps the whole memory otherwise: a
    learnt value refines a configured one, so it starts again when that configuration
    changes. The sensor statistics (the yaw rate's low-pass and noise density, the
    standstill dwell) stay, they do not depend on the settings.

    Args:
        aux: the adaptation memory.
        steering_offset: forget the learnt steering offset (``A_STEER_OFFSET`` ...).
        yaw_rate_bias: forget the yaw-rate bias learnt while driving (``A_YAW_BIAS`` ...).
        standstill_bias: forget the yaw-rate bias learnt at standstill (``A_STILL_BIAS``,
            its mean and time).
        lateral_force_offsets: forget the learnt Fy offsets (``A_FY_OFFSET`` ...).
    """
    blocks = (
        (steering_offset, (A_STEER_OFFSET, A_STEER_OFFSET_TIME, A_STEER_OFFSET_MEAN)),
        (yaw_rate_bias, (A_YAW_BIAS, A_YAW_BIAS_TIME, A_YAW_BIAS_MEAN)),
        (standstill_bias, (A_STILL_BIAS, A_STILL_MEAN, A_STILL_TIME)),
        (
            lateral_force_offsets,
            (
                *range(A_FY_OFFSET, A_FY_OFFSET + 4),
                *range(A_FY_OFFSET_MEAN, A_FY_OFFSET_MEAN + 4),
                A_FY_OFFSET_TIME,
            ),
        ),
    )
    for forget, entries in blocks:
        if forget:
            for i in entries:
                aux[i] = 0.0


MASS_LOAD_RANGE = (0.5, 2.0)
"""Load sums (as a multiple of the configured weight) the mass is learnt from; others
(a unit error, a wheel reading 0) leave it as it was."""


@numba.njit(cache=True)
def vehicle_mass(
    aux: FloatArray, fz: FloatArray, configured: float, dt: float, time_constant: float
) -> float:
    """The mass of the balances m (dVy/dt + Vx r) = sum Fy and m dVx/dt = ..., kg.

    ``time_constant`` T > 0 (s, ``FilterSettings.mass_from_loads_time``): the mass
    the four measured loads carry, m = sum Fz / g, averaged (the running mean of the
    first T seconds of samples, then an exponential one of time constant T, each
    sample weighted by the time since the previous one), so that a car heavier or
    lighter than ``vehicle.mass`` (passengers, fuel, luggage) keeps its lateral balance:
    a 3 % error in m shifts a steady-state sideslip by about 1.2 deg, since the filter
    must then reconcile m Vx r with a sum of forces 3 % off. Vertical accelerations
    (bumps, heave, pitch) average out over T; aerodynamic downforce or lift does not
    (a car with more than ~1 % of its weight in aerodynamic load at speed: use 0).
    A step without four finite loads, or whose sum is outside ``MASS_LOAD_RANGE`` of
    the configured weight, leaves the average as it was; before the first sample, and
    with T = 0, the configured mass. Kept through filter resets (``aux_reset``).
    """
    if time_constant <= 0.0:
        return configured
    aux[A_MASS_SINCE] += dt
    total = fz[0] + fz[1] + fz[2] + fz[3]
    weight = configured * GRAVITY
    if math.isfinite(total) and MASS_LOAD_RANGE[0] * weight <= total <= MASS_LOAD_RANGE[1] * weight:
        count = aux[A_MASS_COUNT] + 1.0
        aux[A_MASS_COUNT] = count
        g = min(max(aux[A_MASS_SINCE] / time_constant, 1.0 / count), 1.0)
        aux[A_MASS_SINCE] = 0.0
        aux[A_MASS] += g * (total / GRAVITY - aux[A_MASS])
    return aux[A_MASS] if aux[A_MASS] > 0.0 else configured


@numba.njit(cache=True)
def low_slip_time(aux: FloatArray, axle: int, low: bool, dt: float) -> float:
    """Time axle ``axle``'s |slip angle| has been at or below the threshold, s.

    ``low``: it is at this step. The clock runs while it is and restarts at 0 when it
    is not (``FilterSettings.observability_dwell_time``; reset with the memory).
    """
    if low:
        aux[A_LOW_SLIP + axle] += dt
    else:
        aux[A_LOW_SLIP + axle] = 0.0
    return aux[A_LOW_SLIP + axle]


@numba.njit(cache=True)
def free_rolling_time(
    aux: FloatArray, fy: FloatArray, fz: FloatArray, speed: float, dt: float
) -> tuple[float, float, float]:
    """(t, dwell, ay): the sample's time and how long the axles have rolled free, s; ay m/s^2.

    Low-passes each axle's sum Fy / sum Fz (``AXLE_FORCE_FILTER_TIME``); both below
    ``ZERO_FORCE_FRACTION`` above ``OFFSET_MIN_SPEED`` is free rolling. ``t`` is the
    time since the previous step with every wheel's Fy and Fz (at most
    ``ADAPT_MAX_DT``), 0 on a step without them or when the axles are not free rolling
    (nothing to learn from); ``dwell`` is the time free rolling has lasted without a
    break (0 once it broke; unchanged on a step without forces); ``ay`` is the lateral
    acceleration of the low-passed forces, g sum Fy / sum Fz (the axle ratios weighed
    by their loads; on a flat road sum Fz = m g).

    Args:
        aux: the adaptation memory (``A_AXLE_RATIO`` ... ``A_FORCE_SINCE``, ``A_FREE_TIME``).
        fy: wheel-frame Fy (4,), N.
        fz: the (low-passed) wheel loads (4,), N.
        speed: Vx, m/s.
        dt: this step's time, s.
    """
    aux[A_FORCE_SINCE] += dt
    load_f = fz[0] + fz[1]
    load_r = fz[2] + fz[3]
    if not (load_f > 0.0 and load_r > 0.0):  # missing (NaN) or absurd loads
        return 0.0, aux[A_FREE_TIME], 0.0
    ratio_f = (fy[0] + fy[1]) / load_f
    ratio_r = (fy[2] + fy[3]) / load_r
    if not (math.isfinite(ratio_f) and math.isfinite(ratio_r)):
        return 0.0, aux[A_FREE_TIME], 0.0
    t = min(aux[A_FORCE_SINCE], ADAPT_MAX_DT)
    aux[A_FORCE_SINCE] = 0.0
    if aux[A_AXLE_RATIO_INIT] == 0.0:
        aux[A_AXLE_RATIO] = ratio_f
        aux[A_AXLE_RATIO + 1] = ratio_r
        aux[A_AXLE_RATIO_INIT] = 1.0
    else:
        g = min(t / AXLE_FORCE_FILTER_TIME, 1.0)
        aux[A_AXLE_RATIO] += g * (ratio_f - aux[A_AXLE_RATIO])
        aux[A_AXLE_RATIO + 1] += g * (ratio_r - aux[A_AXLE_RATIO + 1])
    free = (
        abs(aux[A_AXLE_RATIO]) < ZERO_FORCE_FRACTION
        and abs(aux[A_AXLE_RATIO + 1]) < ZERO_FORCE_FRACTION
        and speed > OFFSET_MIN_SPEED
    )
    if free:
        aux[A_FREE_TIME] += t
    else:
        aux[A_FREE_TIME] = 0.0
        t = 0.0
    ay = GRAVITY * (aux[A_AXLE_RATIO] * load_f + aux[A_AXLE_RATIO + 1] * load_r) / (load_f + load_r)
    return t, aux[A_FREE_TIME], ay


@numba.njit(cache=True, inline="always")
def _noise_density(aux: FloatArray, i_noise: int, i_time: int, diff: float, since: float) -> None:
    """The gyro's white-noise density q, (rad/s)^2 s, from one first difference.

    For white noise of variance sigma^2 per sample E[(r_k - r_k-1)^2] / 2 = sigma^2, and
    q = sigma^2 dt: ``aux[i_noise]`` averages 0.5 diff^2 since over ``BIAS_NOISE_TIME``
    (plainly until that has been seen; ``aux[i_time]`` is the time so far, s).
    """
    aux[i_time] += since
    g = since / min(aux[i_time], BIAS_NOISE_TIME)
    aux[i_noise] += g * (0.5 * diff * diff * since - aux[i_noise])


@numba.njit(cache=True, inline="always")
def _learn_mean(
    aux: FloatArray,
    i_mean: int,
    i_time: int,
    sample: float,
    t: float,
    learning_time: float,
    prior_time: float,
) -> float:
    """One sample into a learnt zero error: the mean shrunk towards 0 (module docstring).

    ``aux[i_time]`` (t_sum, s) grows by ``t``; ``aux[i_mean]`` is the time-weighted mean
    of the samples, a plain one until ``learning_time`` T has been seen and an
    exponential one of time constant T after; returns mean t_sum / (t_sum + t0), t0 =
    ``prior_time`` (s).
    """
    aux[i_time] += t
    learnt = aux[i_time]
    aux[i_mean] += t / min(learnt, learning_time) * (sample - aux[i_mean])
    return aux[i_mean] * learnt / (learnt + prior_time)


@numba.njit(cache=True)
def learn_yaw_rate_bias(
    aux: FloatArray,
    t: float,
    dwell: float,
    ay: float,
    yaw_rate: float,
    speed: float,
    dt: float,
    learning_time: float,
) -> float:
    """The learnt yaw-rate bias b_hat, rad/s (module docstring; 0 when T <= 0).

    Args:
        aux: the adaptation memory (``A_YAW_BIAS`` ... ``A_YAW_NOISE_TIME``).
        t: ``free_rolling_time``'s t of this step (0: not free rolling), s.
        dwell: ``free_rolling_time``'s dwell of this step, s.
        ay: ``free_rolling_time``'s lateral acceleration, m/s^2.
        yaw_rate: measured r less the configured ``yaw_rate_bias``, rad/s.
        speed: Vx, m/s (above ``OFFSET_MIN_SPEED`` wherever t > 0).
        dt: this step's time, s.
        learning_time: T, s.
    """
    if learning_time <= 0.0:
        return 0.0
    aux[A_YAW_SINCE] += dt
    if math.isfinite(yaw_rate):
        since = aux[A_YAW_SINCE]
        aux[A_YAW_SINCE] = 0.0
        if aux[A_YAW_LP_INIT] == 0.0:
            aux[A_YAW_LP] = yaw_rate
            aux[A_YAW_LP_INIT] = 1.0
        elif since <= ADAPT_MAX_DT:
            # low-passed like the axle forces, so that the sample bound below cuts
            # faults, not the gyro's noise (a cut of noisy samples would shrink the mean)
            aux[A_YAW_LP] += min(since / AXLE_FORCE_FILTER_TIME, 1.0) * (yaw_rate - aux[A_YAW_LP])
            _noise_density(aux, A_YAW_NOISE, A_YAW_NOISE_TIME, yaw_rate - aux[A_YAW_PREV], since)
        else:  # after a gap: start the low-pass again
            aux[A_YAW_LP] = yaw_rate
        aux[A_YAW_PREV] = yaw_rate
    # a step without a yaw rate (an outage) teaches nothing: the low-pass is stale
    if not (t > 0.0 and dwell >= BIAS_DWELL_TIME and math.isfinite(yaw_rate)):
        return aux[A_YAW_BIAS]
    # what the yaw rate has beyond the forces' ay = r Vx (steady driving)
    sample = aux[A_YAW_LP] - ay / speed
    if not abs(sample) <= BIAS_MAX_SAMPLE:
        return aux[A_YAW_BIAS]
    # prior of zero bias, sd BIAS_PRIOR_SCALE, against the mean's noise variance q / t_sum
    prior_time = aux[A_YAW_NOISE] / (BIAS_PRIOR_SCALE * BIAS_PRIOR_SCALE)
    aux[A_YAW_BIAS] = _learn_mean(
        aux, A_YAW_BIAS_MEAN, A_YAW_BIAS_TIME, sample, t, learning_time, prior_time
    )
    return aux[A_YAW_BIAS]


@numba.njit(cache=True)
def learn_standstill_bias(
    aux: FloatArray,
    yaw_rate: float,
    speed: float,
    fy: FloatArray,
    fz: FloatArray,
    dt: float,
    learning_time: float,
) -> None:
    """Learn the gyro's bias from a held step at standstill into ``aux[A_STILL_BIAS]``.

    Standing still the true yaw rate is 0, so the measured one is bias + noise. Once
    the measured |Vx| has stayed at or below ``STANDSTILL_SPEED`` for
    ``STANDSTILL_DWELL``, each finite yaw rate r (less the configured ``yaw_rate_bias``)
    with |r| <= ``STANDSTILL_MAX_RATE`` is a sample, weighed by the time since the
    previous one (at most ``ADAPT_MAX_DT``), unless an axle carries a lateral force
    (|sum Fy| > ``STANDSTILL_FORCE_FRACTION`` of its measured load: a car moving with
    its speed reading 0 turns; checked where the loads are measured):

        b_still = r_mean t_sum / (t_sum + q / s_b^2)

    r_mean the time-weighted mean (exponential with T once T has been seen), q the
    gyro's white-noise density from consecutive samples at standstill
    (E[(r_k - r_k-1)^2] / 2 dt), s_b = ``BIAS_PRIOR_SCALE``: the posterior mean under a
    zero prior, as for the bias learnt while driving. The step takes b_still off the
    yaw rate (``ukf.step``); the memory survives ``aux_reset``.

    Args:
        aux: the adaptation memory (``A_STILL`` ... ``A_STILL_END``).
        yaw_rate: measured r less the configured ``yaw_rate_bias``, rad/s (NaN: none).
        speed: measured Vx, m/s (NaN: none, not a standstill).
        fy: wheel-frame Fy (4,), N.
        fz: measured wheel loads (4,), N (NaN: not measured).
        dt: this step's time, s.
        learning_time: T, s (<= 0: off).
    """
    if learning_time <= 0.0:
        return
    if not abs(speed) <= STANDSTILL_SPEED:  # moving, or no speed measured
        aux[A_STILL_DWELL] = 0.0
        aux[A_STILL_HAVE_PREV] = 0.0
        return
    aux[A_STILL_DWELL] += dt
    aux[A_STILL_SINCE] += dt
    if not (math.isfinite(yaw_rate) and abs(yaw_rate) <= STANDSTILL_MAX_RATE):
        return
    load_f = fz[0] + fz[1]
    load_r = fz[2] + fz[3]
    if load_f > 0.0 and load_r > 0.0:
        lateral_f = abs(fy[0] + fy[1]) <= STANDSTILL_FORCE_FRACTION * load_f
        if not (lateral_f and abs(fy[2] + fy[3]) <= STANDSTILL_FORCE_FRACTION * load_r):
            return
    since = aux[A_STILL_SINCE]
    aux[A_STILL_SINCE] = 0.0
    have_prev = aux[A_STILL_HAVE_PREV] != 0.0
    aux[A_STILL_HAVE_PREV] = 1.0
    diff = yaw_rate - aux[A_STILL_PREV]
    aux[A_STILL_PREV] = yaw_rate
    if not (have_prev and since <= ADAPT_MAX_DT):
        return
    _noise_density(aux, A_STILL_NOISE, A_STILL_NOISE_TIME, diff, since)
    if aux[A_STILL_DWELL] < STANDSTILL_DWELL:
        return
    prior_time = aux[A_STILL_NOISE] / (BIAS_PRIOR_SCALE * BIAS_PRIOR_SCALE)
    aux[A_STILL_BIAS] = _learn_mean(
        aux, A_STILL_MEAN, A_STILL_TIME, yaw_rate, since, learning_time, prior_time
    )


@numba.njit(cache=True)
def learn_lateral_force_offsets(
    aux: FloatArray,
    fy: FloatArray,
    fz: FloatArray,
    steer: FloatArray,
    yaw_rate: float,
    speed: float,
    mass: float,
    lf: float,
    lr: float,
    dt: float,
    learning_time: float,
    offsets: FloatArray,
) -> None:
    """The learnt zero errors of the four wheels' Fy into ``offsets`` (N; module docstring).

    Straight driving is judged from the yaw rate alone (a biased wheel must not decide
    it): its low-pass (``STRAIGHT_FILTER_TIME``) times Vx below ``STRAIGHT_MAX_AY``
    above ``OFFSET_MIN_SPEED`` for ``STRAIGHT_DWELL_TIME`` without a break. Each wheel's
    sample is then what its Fy carries beyond the steady balance of the measured yaw
    rate, its share (by load) of the axle's m r Vx lr / L (front) or m r Vx lf / L
    (rear), r the low-passed yaw rate:

        o_i = Fy_i - Fz_i / (Fz_L + Fz_R) m r Vx l_other / L       (N)

    and the learnt offset is the samples' time-weighted mean (as for the steering
    offset) shrunk towards 0 by a prior of sd ``FORCE_OFFSET_PRIOR_SCALE``:
    o_hat_i = mean_i t_sum / (t_sum + q_i / s^2), q_i the sample's white-noise density
    (N^2 s) from consecutive samples. Samples beyond ``FORCE_OFFSET_MAX_FRACTION`` of the
    wheel's load are not learnt from. ``offsets`` is left at the last values on a step
    without four finite Fy and positive loads; all 0 when ``learning_time`` <= 0.

    Args:
        aux: the adaptation memory (``A_FY_OFFSET`` ... ``A_STRAIGHT_LP_INIT``).
        fy: the measured wheel-frame Fy (4,), N.
        fz: the (low-passed) wheel loads (4,), N.
        steer: the measured road-wheel angles FL FR RL RR, rad (the front ones' mean
            must hold steady).
        yaw_rate: r with its configured and standstill bias removed, rad/s (NaN: none).
        speed: Vx, m/s (NaN: none; the straight-driving test then waits).
        mass: the vehicle mass, kg.
        lf: CoG to the front axle, m.
        lr: CoG to the rear axle, m.
        dt: this step's time, s.
        learning_time: T, s (``lateral_force_offset_learning_time``).
        offsets: (4,) out, N.
    """
    if learning_time <= 0.0:
        for i in range(4):
            offsets[i] = 0.0
        return
    for i in range(4):
        offsets[i] = aux[A_FY_OFFSET + i]
    aux[A_FY_SINCE] += dt
    aux[A_STRAIGHT_SINCE] += dt
    have = math.isfinite(yaw_rate) and math.isfinite(speed)
    if have:  # judged on steps with a yaw rate and a speed (not a prediction sub-step's)
        since = min(aux[A_STRAIGHT_SINCE], ADAPT_MAX_DT)
        aux[A_STRAIGHT_SINCE] = 0.0
        front_steer = 0.5 * (steer[0] + steer[1])
        if aux[A_STRAIGHT_LP_INIT] == 0.0:
            aux[A_STRAIGHT_LP] = yaw_rate
            aux[A_STRAIGHT_STEER_LP] = front_steer
            aux[A_STRAIGHT_LP_INIT] = 1.0
        else:
            g = min(since / STRAIGHT_FILTER_TIME, 1.0)
            aux[A_STRAIGHT_LP] += g * (yaw_rate - aux[A_STRAIGHT_LP])
            aux[A_STRAIGHT_STEER_LP] += g * (front_steer - aux[A_STRAIGHT_STEER_LP])
        straight = (
            speed > OFFSET_MIN_SPEED
            and abs(aux[A_STRAIGHT_LP] * speed) < STRAIGHT_MAX_AY
            and abs(front_steer - aux[A_STRAIGHT_STEER_LP]) < STRAIGHT_MAX_STEER_CHANGE
        )
        if straight:
            aux[A_STRAIGHT_TIME] += since
        else:
            aux[A_STRAIGHT_TIME] = 0.0
            aux[A_FY_HAVE_PREV] = 0.0
    for i in range(4):
        have = have and math.isfinite(fy[i]) and fz[i] > 0.0
    if not have:
        return
    t = min(aux[A_FY_SINCE], ADAPT_MAX_DT)
    aux[A_FY_SINCE] = 0.0
    if aux[A_STRAIGHT_TIME] < STRAIGHT_DWELL_TIME:
        return
    ay = aux[A_STRAIGHT_LP] * speed
    wheelbase = lf + lr
    front = mass * ay * lr / wheelbase
    rear = mass * ay * lf / wheelbase
    have_prev = aux[A_FY_HAVE_PREV] != 0.0
    aux[A_FY_OFFSET_TIME] += t
    learnt = aux[A_FY_OFFSET_TIME]
    w = t / min(learnt, learning_time)
    if have_prev:
        aux[A_FY_NOISE_TIME] += t
    for i in range(4):
        axle = front if i < 2 else rear
        first = 0 if i < 2 else 2
        sample = fy[i] - fz[i] / (fz[first] + fz[first + 1]) * axle
        if have_prev:
            diff = sample - aux[A_FY_PREV + i]
            gn = t / min(aux[A_FY_NOISE_TIME], BIAS_NOISE_TIME)
            aux[A_FY_NOISE + i] += gn * (0.5 * diff * diff * t - aux[A_FY_NOISE + i])
        aux[A_FY_PREV + i] = sample
        if abs(sample) <= FORCE_OFFSET_MAX_FRACTION * fz[i]:
            aux[A_FY_OFFSET_MEAN + i] += w * (sample - aux[A_FY_OFFSET_MEAN + i])
        if learnt < FORCE_OFFSET_MIN_TIME:
            continue
        prior_time = aux[A_FY_NOISE + i] / (FORCE_OFFSET_PRIOR_SCALE * FORCE_OFFSET_PRIOR_SCALE)
        learnt_offset = aux[A_FY_OFFSET_MEAN + i] * learnt / (learnt + prior_time)
        # a zero error, not the tens of N a healthy car's straight-line forces carry
        o8 = learnt_offset**8
        aux[A_FY_OFFSET + i] = learnt_offset * o8 / (o8 + FORCE_OFFSET_KNEE**8)
        offsets[i] = aux[A_FY_OFFSET + i]
    aux[A_FY_HAVE_PREV] = 1.0


@numba.njit(cache=True)
def learn_steering_offset(
    aux: FloatArray,
    t: float,
    steer: FloatArray,
    static_offset: float,
    speed: float,
    yaw_rate: float,
    wheelbase: float,
    learning_time: float,
) -> float:
    """The learnt front steering offset o_hat, rad (module docstring; 0 when T <= 0).

    Args:
        aux: the adaptation memory (``A_STEER_OFFSET`` ... ``A_STEER_OFFSET_MEAN``).
        t: ``free_rolling_time``'s t of this step (0: not free rolling), s.
        steer: measured road-wheel angles FL FR RL RR, rad.
        static_offset: the configured ``steering_offset``, rad, taken off the front
            angles first, so that o_hat is what remains.
        speed: Vx, m/s.
        yaw_rate: r with its configured and learnt bias removed, rad/s.
        wheelbase: L = lf + lr, m.
        learning_time: T, s.
    """
    if learning_time <= 0.0:
        return 0.0
    if not (t > 0.0 and math.isfinite(yaw_rate)):
        return aux[A_STEER_OFFSET]
    sample = 0.5 * (steer[0] + steer[1]) - static_offset - math.atan(wheelbase * yaw_rate / speed)
    if not abs(sample) <= OFFSET_MAX_SAMPLE:
        return aux[A_STEER_OFFSET]
    aux[A_STEER_OFFSET] = _learn_mean(
        aux, A_STEER_OFFSET_MEAN, A_STEER_OFFSET_TIME, sample, t, learning_time,
        OFFSET_PRIOR_TIME,
    )  # fmt: skip
    return aux[A_STEER_OFFSET]


@numba.njit(cache=True)
def gyro_interval(aux: FloatArray, yaw_rate: float, dt: float) -> float:
    """The gyro's sample interval: the time between its last two finite yaw rates, s.

    Called every step (``dt`` s; a 100 Hz gyro run as 1 ms prediction sub-steps has
    a finite ``yaw_rate`` on every tenth). An interval longer than ``GYRO_MAX_INTERVAL``
    (an outage) keeps the previous one. 0 until a first interval has been seen.
    """
    aux[A_GYRO_SINCE] += dt
    if math.isfinite(yaw_rate):
        if aux[A_GYRO_SINCE] <= GYRO_MAX_INTERVAL:
            aux[A_GYRO_INTERVAL] = aux[A_GYRO_SINCE]
        aux[A_GYRO_SINCE] = 0.0
    return aux[A_GYRO_INTERVAL]


@numba.njit(cache=True)
def scale_yaw_rate_noise(
    Qs: FloatArray, state: int, interval: float, nominal: float, exponent: float
) -> None:  # fmt: skip
    """Scale the yaw-rate state's process noise by the gyro's sample interval, in place.

    The variance of state ``state`` (its row and column of ``Qs``) is multiplied by
    (T / T0)^k, T = ``interval`` clamped to [T0, ``GYRO_MAX_INTERVAL``], T0 = ``nominal``
    (``nominal_sample_time``, s), k = ``exponent`` (``yaw_rate_noise_interval_exponent``;
    0 or no interval yet: unchanged). Module docstring.
    """
    if exponent <= 0.0 or state < 0 or interval <= 0.0 or nominal <= 0.0:
        return
    t = min(max(interval, nominal), GYRO_MAX_INTERVAL)
    w = math.sqrt((t / nominal) ** exponent)
    if w == 1.0:
        return
    n = Qs.shape[0]
    for b in range(n):
        Qs[state, b] *= w
        Qs[b, state] *= w


@numba.njit(cache=True)
def advance_clocks(aux: FloatArray, mfull: int, dt: float) -> None:
    """Time since each wheel's last load and each row's last R adaptation += dt (every step).

    So that the load filter and the R adaptation weigh a sample by the time it stands
    for: a 100 Hz sample after nine 1 ms prediction sub-steps counts 10 ms, as at 1 kHz
    ten samples do.
    """
    for i in range(4):
        aux[A_FZ_SINCE + i] += dt
    for r in range(mfull):
        aux[A_RSCALE + 4 * mfull + r] += dt


@numba.njit(cache=True)
def filter_loads(aux: FloatArray, fz: FloatArray, tau: float, out: FloatArray) -> None:
    """Low-passed wheel loads into ``out`` (4,), N; ``tau`` <= 0 passes ``fz`` through.

    Call ``advance_clocks`` first in the step: a load's gain spans the time since the
    wheel's previous one.
    """
    if tau <= 0.0:
        for i in range(4):
            out[i] = fz[i]
        return
    init = aux[A_FZ_INIT] != 0.0
    for i in range(4):
        v = fz[i]
        if math.isfinite(v):
            # the gain spans the time since this wheel's last load (``advance_clocks``)
            g = min(aux[A_FZ_SINCE + i] / tau, 1.0)
            aux[A_FZ_SINCE + i] = 0.0
            if not init or not math.isfinite(aux[A_FZ + i]):
                aux[A_FZ + i] = v
            else:
                aux[A_FZ + i] += g * (v - aux[A_FZ + i])
        elif not init:
            aux[A_FZ + i] = math.nan
        out[i] = aux[A_FZ + i]
    aux[A_FZ_INIT] = 1.0


@numba.njit(cache=True)
def update_excitation(
    aux: FloatArray,
    steer: FloatArray,
    yaw_rate: float,
    speed: float,
    lf: float,
    lr: float,
    dt: float,
    window: float,
    reference: float,
    filter_time: float,
) -> float:
    """Advance the excitation monitor by one step and return e in [0, 1] (module docstring).

    Time (the window, the settling time, the ring clock) advances on every step; a
    step without a finite yaw rate or speed (a prediction-only sub-step, an outage)
    does not feed the low-pass, which keeps its value.
    """
    if window <= 0.0:
        return 1.0
    fed = math.isfinite(yaw_rate) and math.isfinite(speed) and speed > 0.0
    # the low-pass gain of a fed step spans the time since the last one (sub-steps
    # of a 100 Hz trigger, short outages), so its time constant is that of the clock
    aux[A_SINCE] += dt
    g = 1.0 if filter_time <= 0.0 else min(aux[A_SINCE] / filter_time, 1.0)
    if fed:
        aux[A_SINCE] = 0.0
        kf = 0.5 * (steer[0] + steer[1]) - lf * yaw_rate / speed
        kr = 0.5 * (steer[2] + steer[3]) + lr * yaw_rate / speed
        if aux[A_LP_INIT] == 0.0:
            aux[A_LP] = kf
            aux[A_LP + 1] = kr
            for k in range(RING):
                aux[A_RING + 2 * k] = kf
                aux[A_RING + 2 * k + 1] = kr
            aux[A_LP_INIT] = 1.0
        _update_noise(aux, kf, kr, g * filter_time if filter_time > 0.0 else dt)
        aux[A_GAIN] = g
        aux[A_LP] += g * (kf - aux[A_LP])
        aux[A_LP + 1] += g * (kr - aux[A_LP + 1])
    elif aux[A_LP_INIT] == 0.0:
        return 0.0
    aux[A_ELAPSED] += dt
    aux[A_CLOCK] += dt
    n = min(max(int(round(window / RING_PERIOD)), 1), RING)
    # 1e-9 s: a stamp-rounded 10 ms step (9.99999 ms) still counts as one ring period
    if aux[A_CLOCK] >= RING_PERIOD - 1e-9:
        aux[A_CLOCK] = 0.0
        i = int(aux[A_INDEX]) % n
        aux[A_RING + 2 * i] = aux[A_LP]
        aux[A_RING + 2 * i + 1] = aux[A_LP + 1]
        aux[A_INDEX] = float((i + 1) % n)
        width = 0.0
        for c in range(2):
            lo = aux[A_RING + c]
            hi = lo
            for k in range(1, n):
                v = aux[A_RING + 2 * k + c]
                lo = min(lo, v)
                hi = max(hi, v)
            # what the measurement noise alone spans: variance of a first-order
            # low-pass of white noise, sigma^2 g / (2 - g) per fed sample
            gf = aux[A_GAIN]
            floor = NOISE_FLOOR_SIGMAS * math.sqrt(aux[A_NOISE + c] * gf / (2.0 - gf))
            width = max(width, hi - lo - floor)
        aux[A_EXC] = min(max(width, 0.0) / reference, 1.0)
    if aux[A_ELAPSED] < window + 5.0 * filter_time:
        return 0.0
    return aux[A_EXC]


@numba.njit(cache=True)
def _update_noise(aux: FloatArray, kf: float, kr: float, dt: float) -> None:
    """Noise variance of the raw kinematic slips: sigma^2 ~ mean((k_i - k_(i-1))^2) / 2.

    Consecutive fed samples only; the slow signal adds (dk/dt dt)^2 / 2, small at
    the sensor rate, so the estimate errs towards more noise (less excitation).
    """
    if aux[A_PREV_OK] != 0.0:
        h = min(dt / NOISE_TIME, 1.0)
        for c, k in ((0, kf), (1, kr)):
            d = k - aux[A_PREV + c]
            aux[A_NOISE + c] += h * (0.5 * d * d - aux[A_NOISE + c])
    else:
        # first sample: no variance yet (no floor until two samples are seen)
        aux[A_NOISE] = 0.0
        aux[A_NOISE + 1] = 0.0
    aux[A_PREV] = kf
    aux[A_PREV + 1] = kr
    aux[A_PREV_OK] = 1.0


@numba.njit(cache=True, inline="always")
def _r_scale(aux: FloatArray, mfull: int, r: int) -> float:
    """The factor on R_rr of row r: s_r c_r, each at least 1 (fresh, zeroed memory too)."""
    return max(aux[A_RSCALE + r], 1.0) * max(aux[A_RSCALE + B_COLOUR * mfull + r], 1.0)


@numba.njit(cache=True)
def scaled_noise(
    Q: FloatArray, R: FloatArray, aux: FloatArray, stiff: tuple, exc: float,
    adaptive: bool, Qs: FloatArray, Rs: FloatArray,
) -> None:  # fmt: skip
    """Qs = Q with stiffness rows/columns scaled by sqrt(e); Rs = R sqrt(s_r s_s) or R.

    The stiffness variances are scaled by e; Rs is scaled only when ``adaptive``. A
    scale below 1 (memory never reset: a live retune keeps x and P in fresh, zeroed
    buffers) counts as 1, so R is never scaled to 0 (a singular innovation covariance
    would fail the step and reset the filter).
    """
    n = Q.shape[0]
    m = R.shape[0]
    for a in range(n):
        for b in range(n):
            Qs[a, b] = Q[a, b]
    e = max(exc, 0.0)
    if adaptive:
        mean_scale = 0.0
        for a in range(m):
            mean_scale += _r_scale(aux, m, a)
        mean_scale /= m
        if mean_scale > 1.0:
            e /= mean_scale
    if e < 1.0:
        w = math.sqrt(e)
        for i in stiff:
            for b in range(n):
                Qs[i, b] *= w
                Qs[b, i] *= w
    for a in range(m):
        for b in range(m):
            Rs[a, b] = R[a, b]
            if adaptive:
                Rs[a, b] *= math.sqrt(_r_scale(aux, m, a) * _r_scale(aux, m, b))


@numba.njit(cache=True)
def adapt_measurement_noise(
    aux: FloatArray, R: FloatArray, y: FloatArray, S: FloatArray, idx: FloatArray, m: int,
    time_constant: float, max_scale: float, colour_time: float,
) -> None:  # fmt: skip
    """Variance matching of the R scale of each used row, and its colour factor.

    Module docstring; the colour factor only when ``colour_time`` > 0.

    ``y`` (m,) and ``S`` (m, m) are the innovation and its covariance of the step
    (R already scaled), ``idx[:m]`` the row numbers.
    """
    mfull = R.shape[0]
    for a in range(m):
        r = int(idx[a])
        # the time this update stands for: since the row's last one (``advance_clocks``)
        since = A_RSCALE + 4 * mfull + r
        last = A_RSCALE + 5 * mfull + r
        # the time since the row's previous update, but no more than the interval
        # before it: the first sample after an outage counts one sensor period
        step = min(aux[since], ADAPT_MAX_DT)
        if aux[last] > 0.0:
            step = min(step, aux[last])
        aux[last] = aux[since]
        aux[since] = 0.0
        count = aux[A_RSCALE + mfull + r] + 1.0
        aux[A_RSCALE + mfull + r] = count
        g = min(max(step / time_constant, 1.0 / count), 1.0)
        s = aux[A_RSCALE + r]
        base = R[r, r]
        colour = A_RSCALE + B_COLOUR * mfull + r
        hph = S[a, a] - s * max(aux[colour], 1.0) * base
        target = (y[a] * y[a] - hph) / base
        s += g * (target - s)
        aux[A_RSCALE + r] = min(max(s, 1.0), max_scale)
        if colour_time <= 0.0 or step <= 0.0 or not S[a, a] > 0.0:
            continue
        nu = y[a] / math.sqrt(S[a, a])
        # the colour of the noise, not of a fault: an innovation beyond COLOUR_MAX_NU
        # standard deviations (a wrong speed, a stuck sensor) leaves the factor alone
        if abs(nu) > COLOUR_MAX_NU:
            continue
        fast = A_RSCALE + B_COLOUR_FAST * mfull + r
        slow = A_RSCALE + B_COLOUR_SLOW * mfull + r
        nu2 = A_RSCALE + B_COLOUR_NU2 * mfull + r
        band2 = A_RSCALE + B_COLOUR_BAND2 * mfull + r
        h1 = min(step / colour_time, 1.0)
        h2 = min(step / (COLOUR_SLOW_RATIO * colour_time), 1.0)
        aux[fast] += h1 * (nu - aux[fast])
        aux[slow] += h2 * (nu - aux[slow])
        band = aux[fast] - aux[slow]
        aux[nu2] += g * (nu * nu - aux[nu2])
        aux[band2] += g * (band * band - aux[band2])
        w = h1 / (2.0 - h1) + h2 / (2.0 - h2) - 2.0 * h1 * h2 / (1.0 - (1.0 - h1) * (1.0 - h2))
        white = aux[nu2] * w
        c = aux[band2] / white if white > 0.0 else 1.0
        aux[colour] = min(max(c, 1.0), max_scale)


@numba.njit(cache=True)
def gate_open_flags(aux: FloatArray, mfull: int, max_time: float) -> FloatArray:
    """Per row 1.0 when the innovation gate must take it this step, else 0.0 (a view of aux).

    A row refused continuously for longer than ``max_time`` (s) is taken again, so a
    filter whose state drifted away from its measurements re-converges instead of
    refusing them for good.
    """
    t0 = A_RSCALE + 2 * mfull
    o0 = A_RSCALE + 3 * mfull
    for r in range(mfull):
        aux[o0 + r] = 1.0 if aux[t0 + r] > max_time else 0.0
    return aux[o0 : o0 + mfull]


@numba.njit(cache=True)
def update_gate_times(aux: FloatArray, mfull: int, gated_bits: int, dt: float) -> None:
    """Refused time per row: + dt for a row in ``gated_bits``, 0 once a row is inside the gate.

    A row taken only because its gate was open (outside the gate, flagged 2.0 by
    ``ukf.core.gate_rows``) keeps its time, so it stays open until the filter has
    re-converged to it instead of being refused again at the next step.
    """
    t0 = A_RSCALE + 2 * mfull
    o0 = A_RSCALE + 3 * mfull
    for r in range(mfull):
        if gated_bits >> r & 1:
            aux[t0 + r] += dt
        elif aux[o0 + r] != 2.0:
            aux[t0 + r] = 0.0
