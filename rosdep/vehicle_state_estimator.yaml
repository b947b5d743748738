# rosdep rules for the pip-only dependencies that ros/rosdistro does not define for
# Ubuntu 24.04 (noble). Register once, then `rosdep update`:
#
#   echo "yaml file://$PWD/rosdep/vehicle_state_estimator.yaml" | \
#       sudo tee /etc/ros/rosdep/sources.list.d/50-vehicle-state-estimator.list
#
# python3-numba: rosdistro's key lists Ubuntu bionic/focal only; the package needs a numba
# that matches the numpy it runs with, so it is installed from PyPI like mcap and rosbags.
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-zstandard-pip:
  debian:
    pip:
      packages: [zstandard]
  ubuntu:
    pip:
      packages: [zstandard]
python3-lz4-pip:
  debian:
    pip:
      packages: [lz4]
  ubuntu:
    pip:
      packages: [lz4]
python3-optuna-pip:
  debian:
    pip:
      packages: [optuna]
  ubuntu:
    pip:
      packages: [optuna]
python3-cmaes-pip:
  debian:
    pip:
      packages: [cmaes]
  ubuntu:
    pip:
      packages: [cmaes]
