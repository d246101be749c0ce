"""exo_control: joint references -> motor commands.

rclpy-free core: ``joint_map`` (joint <-> motor side through the knee linkage), ``limits``
(Table 1 ranges, torque and speed limits), ``control_law`` (feed-forward + PD), ``safety``
(DISABLED / STANDING / WALKING / FAULT / ESTOP), ``trajectory`` (reference chunks sampled per
cycle), ``controller`` (one cycle's update, called from the CAN driver's bus cycle). ROS 2 shell:
``controller_node``, composed with the driver by exo_bringup's ``control_process``.
"""
