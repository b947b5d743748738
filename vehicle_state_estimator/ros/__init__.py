"""The ROS 2 edge of the package.

The rclpy node, its parameter declaration, output publishers, message types and QoS,
the bag player and the live-node benchmark. Nothing outside this package imports
rclpy; nothing inside it does filter maths.
"""
