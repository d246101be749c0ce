# The graph profiles: the bus cycle's rate and the timeouts the node graph runs with, by where it
# runs; read by exo_common.profile (exo-bringup, exo-demo, the launch file, the tests). A profile
# lists only what it changes of the packages' parameter files, which hold the values of the exo
# computer: the "realtime" profile is those files as they are. Per parameter file:
#   can_driver:  exo_can_driver's can_driver.yaml (the CAN driver node and the module emulator node)
#   exo_control: exo_control.yaml (the controller node)
#   exo_model:   exo_model.yaml (the model node; its keys nested as in the file: model_node.horizon_s)
# rate: "file" = the driver's parameter file (sync_period_s: 500 Hz), "machine" = the rule below,
# or Hz. Units: s, Hz; gains N m/rad, N m s/rad.

# The graph at 500 Hz with its emulated modules needs 0.8-1.3 cores (the cycle process 0.4-0.6 of
# it) and a 2-core VM shared with the tests: on this 2-core development VM the 500 Hz walk meets
# the wire's targets in a quiet hour and misses them by a few SYNC periods over 150 % in others
# (benchmarks/control_cycle.py, docs/known-issues.md); at 250 Hz it keeps them with room. So
# "machine": the parameter file's rate with at least full_rate_min_cpus cores, else reduced_rate_hz.
machine_rate:
  full_rate_min_cpus: 4
  reduced_rate_hz: 250.0

# How long a started graph may take to come up (its processes started -> the modules enabled, the
# first references, the recorder recording every topic): the waits of exo-demo and the tests' graphs.
start_timeout_s: 60.0

profiles:
  realtime:                   # the exo computer
    rate: file

  # This development VM (2 cores, four Python processes at 500 Hz) stalls processes for 100-270 ms
  # now and then (measured); a simulated walk here got watchdog timeouts with the real-time values.
  simulation:
    rate: machine
    can_driver:
      feedback_timeout_s: 0.5
      module_timeout_s: 0.6
      heartbeat_timeout_s: 0.4
      command_timeout_s: 0.4
      stale_command_s: 0.03
    exo_control:
      reference_timeout_s: 0.4
      state_timeout_s: 0.4

  # The one-CPU UML guest of the HIL tests (scripts/test-hil), the whole graph on vcan0: the
  # simulation's values, and these over them. Every process (model, control process, emulator,
  # recorder, probe) shares the one CPU: measured there at 250 Hz the CPU was saturated (SYNC p99
  # 67 ms, 4,928 cycles skipped in a 3-stride walk, a knee overspeed FAULT); at 100 Hz one run
  # faulted before the walk; so 50 Hz.
  guest:
    base: simulation
    rate: 50.0
    # five Python processes importing rclpy, numpy and scipy at once on the one slow CPU (each guest
    # system call 21-26 us): measured 2026-12-22, the modules not enabled 60 s after the start and
    # the recorder (at nice 10) not yet past its imports
    start_timeout_s: 240.0
    can_driver:
      # Six processes starting on the one CPU stall each other (measured: all modules' RPDO
      # watchdogs (0.4 s) tripped before the walk started, the driver's 0.5 s feedback timeout during
      # it; on 2026-12-22, with a guest system call at 28 us, the driver's cycle 1.0-1.4 s and the
      # model node 2.4 s, while a nice -20 process in the guest saw no gap over 0.2 s: the CPU
      # oversubscribed, not the guest frozen): here the watchdogs get 2-2.4 s
      feedback_timeout_s: 2.0
      module_timeout_s: 2.4
      heartbeat_timeout_s: 2.0
      command_timeout_s: 2.0
      # a CiA 402 state walk took over the driver's 1 s in the busy guest (the HIL pair's, measured in CI)
      state_change_timeout_s: 3.0
      # SDO answers of the starved emulator came later than 0.3 s (measured 2026-12-22: init failed twice)
      sdo_timeout_s: 2.0
      # the emulated modules share the one CPU with the driver: a SCHED_FIFO driver starved them
      # (measured: CiA 402 walks timed out, the closed loop of test_can_hil oscillated), so the
      # driver runs at normal priority here
      realtime.priority: 0
      realtime.process_priority: 0
      # measured on the 2-core VM's 500 Hz cycle only; here the cycle's lateness is the one CPU
      realtime.gil_hold: 0.0
    exo_control:
      state_timeout_s: 2.0
      reference_timeout_s: 2.0
      # the loop's delay is a period plus the hold (the modules latch a command at the next SYNC):
      # 60 ms at a slow guest's 25 Hz. Gains for 25-50 Hz from the simulated loop
      # (benchmarks/rate_tracking.py --rates 22 25 50 --stalls 0.01): knees 6-7 deg RMS at 25 Hz,
      # 4 at 50 Hz, peak knee speed 7.4 rad/s with 1 % of the SYNCs 2-3 periods late; below 25 Hz
      # the knees begin to oscillate (22 Hz: 9-15 deg), as kd 5 does at 25 Hz. The knees' earlier
      # 25 / 1.5 tracked 16-20 deg at 25 Hz (the guest soaks: 15-18 deg, a knee overspeed FAULT)
      kp_Nm_per_rad: [40.0, 15.0, 40.0, 15.0]
      kd_Nms_per_rad: [8.0, 3.0, 8.0, 3.0]
    exo_model:
      model_node:
        # 5 chunks/s instead of 50: the model, the controller's reception and the recorder do a
        # tenth of the work on the guest's one CPU; a chunk covers 1.5 s, as the model node starved
        # past the 0.4 s horizon mid-walk (measured 2026-12-22)
        publish_rate_hz: 5.0
        horizon_s: 1.5
        # a point every 40 ms (the guest walk's 25-50 Hz cycle) instead of every 10 ms: a quarter of the
        # messages' points to build (measured: the model node 26 % of the guest's CPU with 10 ms). The
        # controller's quintic Hermite between 40 ms points is within 0.012 deg of the 10 ms points'
        # (the effort, linear between points, smears its steps at the support changes over 40 ms)
        point_period_s: 0.04
        loop_priority: 0
