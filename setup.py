"""ament_python package of vehicle_state_estimator (also installable with pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "vehicle_state_estimator"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, f"{package_name}.*", "msg_adapters"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
        (f"share/{package_name}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="vehicle_state_estimator developers",
    maintainer_email="vse@example.com",
    description=(
        "Sideslip and per-tyre cornering stiffness estimation (bicycle and four-wheel UKF) "
        "from yaw rate, steering and load-sensing wheel-bearing tyre forces."
    ),
    license="BSD-3-Clause",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            f"vehicle_state_estimator = {package_name}.node:main",
            f"vse-simulate = {package_name}.simulation.cli:main",
            f"vse-make-sample-bags = {package_name}.simulation.sample_suite:main",
            f"vse-replay = {package_name}.replay.cli:main",
            f"vse-play = {package_name}.player:main",
            f"vse-benchmark = {package_name}.benchmark:main",
            f"vse-tune = {package_name}.tune.cli:main",
        ],
    },
)
