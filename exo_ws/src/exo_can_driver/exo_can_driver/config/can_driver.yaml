# exo_can_driver parameters: read by the driver node, the module emulator node and the library
# (exo_can_driver.config.load). SI units (s, N m) unless the key says otherwise.
/**:
  ros__parameters:
    interface: socketcan          # socketcan (vcan0/can0) | virtual (python-can, in-process tests)
    channels: [vcan0]             # one bus; [can0, can1] with modules.bus = [0, 0, 1, 1] for one bus per leg
    bitrate: 1000000              # bit/s of every bus
    host_node_id: 100             # the host's heartbeat: COB-ID 0x700 + 100
    sync_period_s: 0.002          # control rate 500 Hz: SYNC, TPDO1 x N, update, RPDO1 x N; 1 kHz needs 2 buses
    feedback_window: 0.5          # of the SYNC period: the read step waits this long for every TPDO1 of its SYNC
    host_heartbeat_s: 0.02        # the host's heartbeat period (the modules' consumers watch it)
    module_heartbeat_s: 0.05      # each module's heartbeat period (0x1017)
    heartbeat_timeout_s: 0.1      # a module that misses the host heartbeat this long quick-stops (0x1016)
    module_timeout_s: 0.2         # the driver faults a module whose heartbeat is this old
    feedback_timeout_s: 0.1       # the driver faults a module whose TPDO1 is this old (stale feedback)
    command_timeout_s: 0.05       # a module with no RPDO for this long quick-stops (0x2001)
    tpdo2_divider: 10             # TPDO2 (torque 0x6077, temperature, error code) every 10th SYNC
    mode: CST                     # CST (cyclic synchronous torque) | CSP (cyclic synchronous position)
    # the driver node (can_driver_node) only:
    autostart: false              # init + enable the modules once the node runs (else ~/init, ~/enable)
    stale_command_s: 0.02         # a motor command older than this (from the motor states it used) is not
                                  # applied: zero torque from the next SYNC (loop delay margin ~40 ms)
    state_change_timeout_s: 1.0   # a CiA 402 state walk (~/enable, ~/disable, autostart) taking longer fails
    sdo_timeout_s: 0.3            # how long the SDO client waits for each answer of a module (init, reads)
    boot_timeout_s: 5.0           # how long init waits for each module's boot-up after its NMT reset (no reset
                                  # again while a drive still boots: a retry waits on)
    diagnostics_period_s: 0.5     # /diagnostics
    can_log: ""                   # every frame sent and received to this file: .log (candump) or .asc; "" = none
    realtime:                     # the cycle thread (realtime.py; README "The control cycle" has what each did)
      priority: 50                # SCHED_FIFO priority of the cycle thread, 0 = normal scheduling
      process_priority: 10        # SCHED_FIFO priority of the process's other threads (GIL holders), 0 = normal
      mlockall: true              # lock the process's memory (no page faults on the cycle)
      cpus: [-1]                  # CPU affinity of the cycle thread; [-1] = any
      switch_interval_s: 0.0005   # sys.setswitchinterval: the longest GIL hold by another thread (s); 0 = CPython's 5 ms
      gil_hold: 0.15              # of the SYNC period: the end of the sleep before SYNC slept holding the GIL; 0 = off
      gc: freeze                  # freeze = a full collection and gc.freeze() before the first SYNC; default = CPython's
      cpu_latency_us: 0           # CPU latency QoS held by the process (us); 0 = idle CPUs poll; -1 = off
    modules:
      names: [left_hip_motor, left_knee_motor, right_hip_motor, right_knee_motor]   # <leg>_<joint>_motor
      node_ids: [1, 2, 3, 4]                             # CANopen node id of each module
      bus: [0, 0, 0, 0]                                  # index into channels of each module's bus
      encoder_increments: [16384, 16384, 16384, 16384]   # per motor revolution
      gear_ratio: [100.0, 100.0, 100.0, 100.0]           # motor rev per output rev
      rated_torque_Nm: [60.0, 120.0, 60.0, 120.0]        # at the output shaft (0x6076)
      max_torque_Nm: [90.0, 180.0, 90.0, 180.0]          # torque limit (0x6072 = 1500 per mille)
      profile: [exo_module, exo_module, exo_module, exo_module]   # drive profile: config/drives/<name>.yaml or a path
