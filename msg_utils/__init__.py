"""Conversions between the model's numpy data and ROS messages, and the QoS profiles."""
