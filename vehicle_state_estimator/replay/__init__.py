"""Offline replay: bags through the estimation pipeline without a ROS graph (``vse-replay``)."""
