"""Shared, module-independent fixtures of the tests (rclpy imported only by ``context``)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from vehicle_state_estimator.models.synthetic import Manoeuvre, generate, sine_steer

CORE_STIFFNESS = {"bicycle": (9.0e4, 1.6e5), "four_wheel": (4.5e4, 4.5e4, 8.0e4, 8.0e4)}
"""True stiffness of the generated runs, N/rad (30..50 % away from the initial guesses)."""


@pytest.fixture(scope="session", autouse=True)
def _decode_cache(tmp_path_factory):
    """Decoded bags of the batch replay go to a per-session cache, not the user's."""
    import os

    saved = os.environ.get("VSE_CACHE_DIR")
    os.environ["VSE_CACHE_DIR"] = str(tmp_path_factory.mktemp("vse_cache"))
    yield
    if saved is None:
        os.environ.pop("VSE_CACHE_DIR", None)
    else:
        os.environ["VSE_CACHE_DIR"] = saved


@pytest.fixture(scope="session")
def core_sine_runs() -> dict[str, Manoeuvre]:
    """8 s sine steer (2 deg, 0.5 Hz) at 80 km/h per model, SPEC noise, seed 1."""
    return {
        m: generate(m, 8000, sine_steer(np.deg2rad(2.0), 0.5), CORE_STIFFNESS[m], seed=1)
        for m in ("bicycle", "four_wheel")
    }


@pytest.fixture(scope="module")
def context(request):
    """An rclpy Context on the requesting test module's ``DOMAIN_ID`` (shut down after it).

    Each ROS test module picks its own domain id, so that modules run in parallel on
    one machine (several checkouts, a loaded CI host) do not see each other's topics.
    """
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=request.module.DOMAIN_ID)
    yield ctx
    ctx.try_shutdown()


def start_module(module: str, args: list[str], domain_id: int) -> subprocess.Popen:
    """``python -m module *args`` on ROS domain ``domain_id``; stdout+stderr in one text pipe."""
    return subprocess.Popen(
        [sys.executable, "-m", module, *args],
        env=dict(os.environ, ROS_DOMAIN_ID=str(domain_id)),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
