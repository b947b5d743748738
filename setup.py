"""ament_python package of vehicle_state_estimator (also installable with pip).

    pip install .            the node, vse-replay, vse-tune, vse-play, vse-benchmark (rclpy: ROS)
    pip install .[sim]       + the truth simulator (vse-simulate, vse-make-sample-bags)
    pip install .[sim,test]  + pytest
    pip install .[ros]       + rclpy and the message packages from PyPI (no ROS installed)

The lists below and requirements-python.txt / requirements.txt are kept equal by
test/test_node_packaging.py.
"""

from glob import glob

from setuptools import find_packages, setup

package_name = "vehicle_state_estimator"

INSTALL_REQUIRES = [
    "numpy",
    "scipy",
    "pyyaml",
    "filterpy==2.0.0",
    "numba",
    "mcap",
    "zstandard",
    "lz4",
    "rosbags",
    "matplotlib",
    "tqdm",
    "optuna",
    "cmaes",
]
EXTRAS_REQUIRE = {
    # The truth plant of the simulator and the sample bags (BSD-3).
    "sim": ["commonroad-vehicle-models==3.0.2"],
    "test": ["pytest", "hypothesis"],
    # ROS 2 Jazzy from PyPI, for a machine without a ROS installation.
    "ros": [
        "ros-jazzy-rclpy[fastrtps]",
        "ros-jazzy-common-interfaces",
        "ros-jazzy-std-srvs",
        "ros-jazzy-diagnostic-msgs",
        "ros-jazzy-rosgraph-msgs",
    ],
}

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, f"{package_name}.*", "msg_adapters"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
        (f"share/{package_name}/launch", glob("launch/*.launch.py")),
        (f"share/{package_name}/rosdep", glob("rosdep/*.yaml")),
    ],
    python_requires=">=3.10",
    install_requires=["setuptools", *INSTALL_REQUIRES],
    extras_require=EXTRAS_REQUIRE,
    zip_safe=True,
    maintainer="vehicle_state_estimator developers",
    maintainer_email="vse@example.com",
    description=(
        "Sideslip and per-tyre cornering stiffness estimation (bicycle and four-wheel UKF) "
        "from yaw rate, steering and load-sensing wheel-bearing tyre forces."
    ),
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            f"vehicle_state_estimator = {package_name}.console:node",
            f"vse-simulate = {package_name}.console:simulate",
            f"vse-make-sample-bags = {package_name}.console:make_sample_bags",
            f"vse-replay = {package_name}.console:replay",
            f"vse-play = {package_name}.console:play",
            f"vse-benchmark = {package_name}.console:benchmark",
            f"vse-tune = {package_name}.console:tune",
        ],
    },
)
