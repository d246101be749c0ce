"""exo_can_driver: CiA 402 modules over SocketCAN and their emulator (issue 3). Not implemented
yet: this package holds the layout only, so colcon sees the workspace's final shape."""
