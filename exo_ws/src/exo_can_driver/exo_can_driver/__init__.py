"""exo_can_driver: the hip and knee motor-reduction modules as CANopen CiA 402 drives.

rclpy-free core: ``config`` (the parameter file), ``units`` (SI <-> device units), ``bus_load``
(frame accounting and budget), ``cia402`` (drive state machine), ``network`` (counting, guarded
canopen Network), ``sync_cycle`` (the SYNC schedule), ``driver`` (the host side's bus cycle).
ROS 2 shell: ``can_driver_node``. The emulated modules (test equipment) are exo_module_sim.
"""
