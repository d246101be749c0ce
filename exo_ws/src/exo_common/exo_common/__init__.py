"""exo_common: how the exo suite's nodes talk and run.

rclpy-free: ``contract`` (the graph's namespace, topic, service, joint, module and /diagnostics
status names, the fields of /exo/gait_state), ``periodic`` (a periodic loop on absolute deadlines, SCHED_FIFO helper, timing
spreads), ``diagnostics`` (the /diagnostics level rules), ``param_file`` (ROS 2 parameter files
read outside ROS), ``profile`` (the graph's rate and timeout sets by where it runs: realtime,
simulation, guest), ``stamps`` (header stamp -> s), ``polling`` (wait for a condition). rclpy:
``ros_io`` (node runner, high-rate subscriptions, the publisher queue off the real-time thread,
/diagnostics status builder, service call with retry).
"""
__version__ = "0.1.0"
