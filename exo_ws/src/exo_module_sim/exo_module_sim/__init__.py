"""exo_module_sim: test equipment, the hip and knee modules emulated as CANopen CiA 402 slaves.

rclpy-free: ``plant`` (the suspended leg the modules drive), ``emulator`` (the modules' firmware:
NMT, SDO, PDOs on SYNC, CiA 402, watchdogs, injected faults), ``inline_bus`` (python-can's
virtual bus with in-sender-thread delivery for the in-process simulated walk). ROS 2 shells:
``module_emulator_node`` (a process of its own on vcan), ``in_process`` (the control process's
bus source for the simulated walk without vcan).
"""
__version__ = "0.1.0"
