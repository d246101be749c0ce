"""Header stamps as seconds (rclpy-free: any message with header.stamp.sec / .nanosec, a bag's too)."""
from __future__ import annotations


def stamp_s(header) -> float:
    """A std_msgs/Header's stamp in s since the epoch (0.0 for an unstamped message)."""
    return header.stamp.sec + header.stamp.nanosec * 1e-9
