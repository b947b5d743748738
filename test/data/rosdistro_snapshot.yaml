# A small snapshot of ros/rosdistro for the rosdep keys package.xml uses, to check them
# without network access (scripts/check_rosdep_keys.py). Taken from rosdistro's
# rosdep/python.yaml (commit 000730dc5f916eb05b15d3f183bd1c17bf1b4722): the Ubuntu rules
# of the keys below, copied as they are, plus keys looked up and NOT defined there.
# ROS packages (rclpy, std_msgs ...) are resolved by rosdep from jazzy/distribution.yaml;
# `ros_packages` lists the ones package.xml needs, all released into Jazzy.
# Refresh: copy the keys' entries again from rosdistro; a real `rosdep install
# --from-paths . --ignore-src --simulate --os ubuntu:noble` remains the final word.
ros_packages:
  [ament_index_python, builtin_interfaces, diagnostic_msgs, geometry_msgs, launch,
   launch_ros, rcl_interfaces, rclpy, rosgraph_msgs, sensor_msgs, std_msgs, std_srvs]
python_yaml:
  python3-filterpy-pip:
    ubuntu:
      pip:
        packages: [filterpy]
  python3-matplotlib:
    ubuntu: [python3-matplotlib]
  python3-numba:
    ubuntu:
      bionic: [python3-numba]
      focal: [python3-numba]
  python3-numpy:
    ubuntu: [python3-numpy]
  python3-pytest:
    ubuntu: [python3-pytest]
  python3-scipy:
    ubuntu: [python3-scipy]
  python3-tqdm:
    ubuntu:
      '*': [python3-tqdm]
      xenial: null
  python3-yaml:
    ubuntu: [python3-yaml]
not_defined: [python3-mcap, python3-mcap-pip, python3-numba-pip, python3-rosbags,
              python3-rosbags-pip, python3-vehiclemodels-pip]
