# exo_control parameters (controller node and the exo_control library). Per-joint lists follow the
# joint order of exo_model's parameter file (joints: left_hip, left_knee, right_hip, right_knee).
# Joint side: rad, rad/s, N m; motor side = module output shaft (the joint for the hips, rod AF for
# the knees). Joint ranges (Table 1) come from exo_model's parameter file, not from here.
/**:
  ros__parameters:
    kp_Nm_per_rad: [100.0, 60.0, 100.0, 60.0]       # PD on the joint error (feed-forward does the rest)
    kd_Nms_per_rad: [10.0, 4.0, 10.0, 4.0]           # D gain on the joint speed error
    torque_limit_Nm: [80.0, 170.0, 80.0, 170.0]      # motor side, clipped (modules: 90 / 180 N m)
    speed_limit_rad_s: [10.0, 10.0, 10.0, 10.0]      # motor side: above it -> FAULT (walking needs <= 3.6)
    speed_filter_s: 0.05                             # ... once it has lasted this long (drive-style overspeed filter)
    motion_margin_deg: 3.0                           # measured joint beyond Table 1 motion range + margin -> FAULT
    reference_timeout_s: 0.1                         # /exo/reference older than this -> FAULT
    state_timeout_s: 0.1                             # /exo/motor_states older than this -> FAULT
    soft_start_s: 0.5                                # after every enable the torque ramps 0 -> 1 over this (smooth)
    recover_timeout_s: 10.0                          # /exo/recover: the driver's ~/recover must answer within this
