<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vehicle_state_estimator</name>
  <version>0.1.0</version>
  <description>
    Sideslip angle and per-tyre cornering stiffness estimation for road vehicles with a
    bicycle (single-track) or four-wheel (two-track) Unscented Kalman Filter, from yaw rate,
    steering and the tyre forces of load-sensing wheel bearings.
  </description>
  <maintainer email="vse@example.com">vehicle_state_estimator developers</maintainer>
  <license>BSD-3-Clause</license>

  <!-- ROS 2 Jazzy packages -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Python dependencies with a rule for Ubuntu 24.04 in ros/rosdistro -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-filterpy-pip</exec_depend>
  <!-- pip-only keys defined in rosdep/vehicle_state_estimator.yaml of this repository
       (register it as a rosdep source first: README "ROS 2 workspace") -->
  <exec_depend>python3-numba-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-zstandard-pip</exec_depend>
  <exec_depend>python3-lz4-pip</exec_depend>
  <exec_depend>python3-optuna-pip</exec_depend>
  <exec_depend>python3-cmaes-pip</exec_depend>
  <!-- the truth simulator's commonroad-vehicle-models is optional (pip install .[sim]) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
