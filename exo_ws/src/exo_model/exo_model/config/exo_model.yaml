# exo_model parameters: the single source of the model's facts, read by the exo_model library
# (exo_model.params.load) and by the model node (--ros-args --params-file <this file>).
# Units: lengths m, masses kg, inertias kg m^2; angles in deg where the key says _deg (converted to
# rad by the code). Sign conventions (the paper's): hip flexion +, knee flexion -, 0 = upright.
/**:
  ros__parameters:
    # The actuated joints and their order at every interface (the modules add "_motor") are the
    # graph's contract, exo_common/contract.py JOINTS: params.load() adds them as 'joints'. A file
    # that lists 'joints' must list exactly those.

    subject:                       # the paper's reference subject (Sec. II)
      height_m: 1.70               # body height H (the segment lengths scale with it)
      mass_kg: 70.0                # body mass (the segment masses scale with it)
      anthropometry_file: segment_parameters_winter2009.csv   # in exo_model/data, see PROVENANCE.md

    exo:
      # Link lengths of the exoskeleton (Sec. II). Their sum, 0.901 m, equals the subject's hip
      # height 0.530 H (Winter Fig. 4.1), and foot_ankle equals the ankle height 0.039 H: the
      # human-machine rods of the models use these lengths.
      link_lengths_m:
        foot_ankle: 0.066          # l1: sole to ankle joint
        ankle_knee: 0.372          # l2: shank
        knee_hip: 0.463            # l3: thigh
      # Aluminium-alloy parts (2820 kg/m^3, Sec. III.C). The paper gives no masses; these defaults
      # are estimates of a machined frame of this size: a link as a uniform rod along its segment,
      # a module as a point mass. They add to the human segment they are strapped to.
      part_masses_kg:
        thigh_link: 0.9            # uniform over knee_hip
        shank_link: 0.6            # uniform over ankle_knee
        foot_plate: 0.4            # at the foot's centre of mass
        knee_module: 1.1           # motor-reduction module at A (knee_linkage.l_AB_m above the knee)
        hip_module: 1.1            # per hip, stator on the waist: lumped on the torso at the hip
        backpack_waist: 4.0        # backpack + waist mechanism, on the torso
      backpack_com_from_hip_m: 0.25  # backpack + waist centre of mass above the hips

    # Table 1 of the paper. Assist range: where the modules drive the joint while walking at
    # 0.8 m/s; motion range: mechanical limits (the knee's -90 deg is the hard stop).
    joint_ranges_deg:
      hip_assist: [-21.0, 30.0]
      hip_motion: [-30.0, 100.0]
      knee_assist: [-68.0, 0.0]
      knee_motion: [-90.0, 0.0]
      ankle_motion: [-20.0, 20.0]

    # Five-link gear knee (knee_linkage.py has the frame). Chosen by tools/design_knee_linkage.py to
    # reproduce the paper's map: knee 0 -> -68 deg gives module 0 -> -45 deg, crank AF -38 -> -83 deg;
    # monotonic with transmission angles in [40, 140] deg over 0 -> -90 deg; every hinge lies within
    # 60 mm of the thigh axis. l_DE is signed: negative = E lies posterior of the calf axis.
    knee_linkage:
      l_AB_m: 0.200                # module shaft A to knee gear centre B, along the thigh
      l_BC_m: 0.035                # centre distance of the equal gears (R1 = R2 = 17.5 mm)
      l_CD_m: 0.015                # along the calf from C to D
      l_DE_m: -0.025               # perpendicular to the calf from D to E (signed)
      l_AF_m: 0.0575               # crank AF
      zeta1_deg: -38.0             # crank angle with the knee straight (mounting angle)

    gait:
      data_file: fukuchi2018_WBDS01_T03_0p85ms   # _right.csv / _left.csv in exo_model/data
      cadence_file: h2a_subject01_cadence.csv   # the subject's cadence per speed, in exo_model/data
      speed_m_s: 0.8               # walking speed, within the cadence table's speeds; settable at run time
      source_speed_m_s: 0.85       # speed of the data file's trial
      harmonics: 20                # Fourier harmonics kept of each joint curve
      lowpass_cutoff_hz: 4.0       # zero-phase Butterworth (4th order) cutoff, see gait.py
      stance_grf_threshold_N_per_kg: 0.2   # vertical GRF above this = foot on the ground
      clip_smoothing_deg: 1.0      # width of the smooth saturation at the Table 1 assist limits; narrower
                                   # widths stop a limb harder (0.5 deg: 50 N m hip spike), wider ones bend more of the curve

    model_node:
      # /exo/reference is a trajectory chunk (exo_model.reference_stream): points every point_period_s
      # from now to now + horizon_s, sampled by the controller at its own rate (exo_control.trajectory)
      publish_rate_hz: 50.0        # /exo/reference and /exo/gait_state; at most 50 Hz (refused above)
      horizon_s: 0.4               # a chunk covers this far ahead; >= 2 publish periods (refused below). A
                                   # gap in the stream longer than this is a FAULT: Fast DDS holds a
                                   # publication 330-350 ms while it matches a new subscriber (measured,
                                   # docs/known-issues.md), e.g. a recorder or a topic echo started mid-walk
      point_period_s: 0.01         # time between a chunk's points; a whole multiple of step_s
      step_s: 0.01                 # the walk's integration step (runs ahead of wall time by the horizon); each
                                   # step is a whole inverse dynamics: one per point (0.002 cost the model node
                                   # 5 x the CPU, and 5 x the time to catch up after a stall of its process)
      assist_ratio: 1.0            # 0..1 scaling of the feed-forward torque; settable at run time
      ramp_time_s: 2.0             # standing <-> walking blend (quintic, C2)
      start_walking: false         # start walking at launch (else call ~/start)
      loop_priority: 20            # SCHED_FIFO priority of the publishing loop, 0 = normal: the reference
                                   # feeds the control cycle (a starved model node faulted it under load)
      load: ground                 # ground: a wearer walking, ground reaction in the model (ground.py);
                                   # ground_paper: the paper's pinned-ankle models; suspended: exo on a test stand

    ground_model:                  # the "ground" feed-forward (ground.py, ground_feed_forward.py)
      cop_min_grf_N_per_kg: 1.0    # CoP derived from the published ankle moment where the vertical GRF
                                   # exceeds this (about 10 % body weight); held at the nearest such sample below
