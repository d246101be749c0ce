"""exo_can_driver: the hip and knee motor-reduction modules as CANopen CiA 402 drives.

rclpy-free core: ``config`` (the parameter file), ``units`` (SI <-> device units), ``bus_load``
(frame accounting and budget), ``cia402`` (drive state machine), ``network`` (counting, guarded
canopen Network), ``driver`` (host side), ``plant`` and ``emulator`` (module side, for HIL tests).
ROS 2 shells: ``can_driver_node``, ``module_emulator_node``.
"""
