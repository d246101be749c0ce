"""exo_model: the paper's models of the exoskeleton as an rclpy-free library.

Modules: ``params`` (the parameter file), ``segments`` (human + exo rod parameters),
``kinematics`` (D-H chain, swing-ankle workspace), ``knee_linkage`` (five-link gear knee),
``dynamics`` (Lagrange models, single and double support), ``gait`` (0.8 m/s reference),
``requirements`` (motor-module torque/speed), ``report`` (the ``exo-model`` CLI).
SI units throughout (m, kg, s, rad, N m); the paper's signs: hip flexion +, knee flexion -.
"""
__version__ = "0.1.0"
