"""ROS message <-> plain typed samples and arrays; no filter logic, no rclpy import.

Every function reads only message attributes, so rclpy messages and ``rosbags``
dataclasses both work.
"""
