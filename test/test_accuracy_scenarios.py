"""The simulated test plan does what the accuracy targets need (independent of any filter)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from accuracy_support import run
from mcap.reader import make_reader

from vehicle_state_estimator.simulation.accuracy_suite import (
    CARS,
    SCENARIOS,
    TEST_CARS,
    TUNING_CAR,
)
from vehicle_state_estimator.simulation.cli import main as simulate_main
from vehicle_state_estimator.simulation.runner import SimulationConfig
from vehicle_state_estimator.simulation.sensors import NOISE_PRESETS, measure
from vehicle_state_estimator.simulation.truth import secant_stiffness
from vehicle_state_estimator.simulation.vehicles import plant_parameters

CAR = "vw_vanagon"


def test_tuning_car_is_not_a_test_car():
    assert TUNING_CAR in CARS and TUNING_CAR not in TEST_CARS
    assert set(TEST_CARS) | {TUNING_CAR} == set(CARS)


def test_step_steer_is_held_at_least_8_s_at_100_kmh():
    r = run("step", CAR)
    steer = r.steer[:, 0]
    held = np.abs(steer - steer[-1]) < 0.02 * abs(steer[-1])
    first = int(np.argmax(held))
    assert np.all(held[first:]) and r.t[-1] - r.t[first] >= 8.0
    assert np.min(r.vx) * 3.6 >= 99.0


def test_circle_has_at_least_10_s_on_the_circle():
    r = run("circle", CAR)
    c = SCENARIOS["circle"].config
    on = np.abs(r.yaw_rate - r.vx / c.radius) < 0.02 * (c.speed_kmh / 3.6 / c.radius)
    first = int(np.argmax(on))
    assert np.all(on[first:]) and r.t[-1] - r.t[first] >= 10.0


def test_brake_in_a_turn_holds_the_wheel_and_decelerates():
    r = run("brake_turn", CAR)
    c = SCENARIOS["brake_turn"].config
    after = r.t >= c.ramp_start + 0.05
    assert np.ptp(r.steer[after, 0]) < 1e-6
    braking = (r.t > c.ramp_start + 0.5) & (r.t < c.ramp_start + 2.0)
    assert np.mean(r.ax[braking]) == pytest.approx(c.ramp_rate, abs=0.3)
    assert np.all(r.fx[braking].sum(axis=1) < 0.0)
    assert r.vx[-1] * 3.6 == pytest.approx(c.ramp_final_kmh, abs=1.0)
    assert np.min(np.abs(r.yaw_rate[after])) > 0.05, "still turning"


def test_limit_run_reaches_90_percent_of_mu_g():
    r = run("limit", CAR)
    mu = SCENARIOS["limit"].config.mu
    peak_mu = mu * plant_parameters(CAR).tire.p_dy1  # the tyre's peak friction coefficient
    assert np.max(np.abs(r.ay)) >= 0.9 * mu * 9.81
    assert np.max(np.abs(r.ay)) <= 1.05 * peak_mu * 9.81


def test_low_mu_run_is_in_range():
    assert 0.3 <= SCENARIOS["low_mu_dlc"].config.mu <= 0.5


def test_degressive_plant_stiffness_is_not_proportional_to_load():
    """Secant stiffness per newton of load: equal on both sides for the package's tyre,
    lower on the loaded (outer) side for the degressive variant."""
    ratios = {}
    for name in ("step", "step_degressive"):
        r = run(name, CAR)
        late = r.t > 5.0
        c = secant_stiffness(r)[late, :4] / r.fz[late]
        # left turn: the right wheels carry the load
        ratios[name] = np.mean(c[:, 1]) / np.mean(c[:, 0])
    assert ratios["step"] == pytest.approx(1.0, abs=0.03)
    assert ratios["step_degressive"] < 0.85


def test_noise_presets():
    r = run("dlc", CAR)
    spec = measure(r, 1, NOISE_PRESETS["spec"])
    noisy = measure(r, 1, NOISE_PRESETS["force10x_bias"])
    e_spec, e_noisy = spec.fy - r.fy, noisy.fy - r.fy
    assert np.std(e_spec, axis=0) == pytest.approx([math.sqrt(6.3458e3)] * 4, rel=0.05)
    assert np.std(e_noisy, axis=0) == pytest.approx([10 * math.sqrt(6.3458e3)] * 4, rel=0.05)
    assert np.mean(e_noisy, axis=0) == pytest.approx([300.0, 0, 0, 0], abs=30.0)
    assert np.std(noisy.fz - r.fz) == pytest.approx(10 * math.sqrt(6.3458e3), rel=0.05)


def test_invalid_new_options_are_refused():
    with pytest.raises(ValueError, match="brake_turn"):
        SimulationConfig(maneuver="brake_turn").validate()
    with pytest.raises(ValueError, match="load_degression"):
        SimulationConfig(load_degression=1.5).validate()


def test_cli_new_options(tmp_path, capsys):
    out = tmp_path / "b.mcap"
    code = simulate_main([
        "--maneuver", "brake_turn", "--speed-kmh", "60", "--duration", "1.5",
        "--ramp-start", "0.5", "--ramp-rate", "-2", "--ramp-final-kmh", "50",
        "--load-degression", "0.2", "--noise", "force10x_bias", "--rate-hz", "200",
        "--truth-rate-hz", "100", "--output", str(out),
    ])  # fmt: skip
    assert code == 0 and out.is_file()
    with open(out, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}["vse_simulation"]
    assert meta["maneuver"] == "brake_turn" and meta["load_degression"] == "0.2"
    assert meta["noise_fy_bias"] == "(300.0, 0.0, 0.0, 0.0)"
    assert simulate_main(["--maneuver", "brake_turn", "--output", str(tmp_path / "x.mcap")]) == 2
    assert "negative ramp_rate" in capsys.readouterr().err


def test_camber_free_plant_has_no_camber_force_and_says_so(tmp_path):
    """The diagnostic plant (``camber_thrust`` False): no lateral force from camber alone."""
    from vehicle_state_estimator.simulation.tyres import lateral_force

    gamma, fz = math.radians(3.0), 3000.0
    with_camber = plant_parameters(TUNING_CAR).tire
    without = plant_parameters(TUNING_CAR, camber_thrust=False).tire
    # the package's tyre: ~0.1 Fz of camber force at 3 deg and zero slip
    assert abs(lateral_force(0.0, 0.0, gamma, fz, with_camber)) > 0.05 * fz
    assert lateral_force(0.0, 0.0, gamma, fz, without) == 0.0
    # the slip part is untouched
    alpha = math.radians(1.0)
    assert lateral_force(0.0, alpha, 0.0, fz, without) == pytest.approx(
        lateral_force(0.0, alpha, 0.0, fz, plant_parameters(TUNING_CAR).tire), rel=1e-12
    )
    out = tmp_path / "c.mcap"
    args = ["--maneuver", "sine", "--duration", "1.0", "--rate-hz", "200", "--output", str(out)]
    assert simulate_main([*args, "--no-camber-thrust"]) == 0
    with open(out, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}["vse_simulation"]
    assert meta["camber_thrust"] == "False"
    assert SimulationConfig().camber_thrust is True


@pytest.mark.parametrize(
    ("options", "said"),
    [
        (["--mu", "0"], "mu must be in [0.05, 3]"),
        (["--mu", "-1"], "mu must be in [0.05, 3]"),
        (["--maneuver", "circle", "--radius", "0"], "radius must be > 0"),
        (["--truth-rate-hz", "0"], "truth_rate_hz must be > 0"),
        (["--seed", "-1"], "seed must be >= 0"),
        (["--cycles", "-1"], "cycles must be > 0"),
        (["--steer-rate-max", "0"], "steer_rate_max must be > 0"),
        (["--maneuver", "brake_turn"], "e.g. --ramp-rate -3 --ramp-final-kmh 40"),
        (["--maneuver", "brake_turn", "--ramp-rate", "-3", "--ramp-final-kmh", "40",
          "--duration", "3"], "the speed ramp starts at ramp_start 6 s, after the 3 s recorded"),
    ],
)  # fmt: skip
def test_bad_simulator_options_are_one_line_before_simulating(tmp_path, capsys, options, said):
    """Before: a ValueError / ZeroDivisionError traceback (the seed's after the whole run),
    or a brake_turn whose braking was never recorded, written without a word."""
    out = tmp_path / "b.mcap"
    assert simulate_main([*options, "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert said in err and "Traceback" not in err and not out.exists(), err
