# exo_bringup recorder parameters (the `recorder` node and exo_bringup.bag). The default topics are
# everything the suite publishes (exo_common.contract.TOPICS); relative names resolve in the
# recorder's namespace (the graph's: reference -> /exo/reference). A topic that is not there yet is
# subscribed when it appears.
/**:
  ros__parameters:
    output: ""                       # bag directory (must not exist yet); "" = rosbag2_YYYY_MM_DD-HH_MM_SS here
                                     # (as ros2 bag record names it)
    # the topics recorded: relative names resolve in the recorder's namespace (the graph's:
    # reference -> /exo/reference); /diagnostics is absolute
    topics: [reference, gait_state, motor_commands, motor_states, joint_states, /diagnostics]
    # recorded when they appear, no warning while they are absent: the operator panel's actions
    optional_topics: [operator_events]
    record_at_start: true            # open the bag (output) at start; false = wait for ~/start
    next_bag: ""                     # name of the bag ~/start opens, beside output (settable); "" = rosbag2_<time>
    discovery_period_s: 0.5          # how often the graph is searched for configured topics not yet recorded
    max_bag_size: 0                  # bytes of messages per storage file before a split (ros2 bag record -b); 0 = no
    max_bag_duration_s: 0.0          # s of log time per storage file before a split (ros2 bag record -d); 0 = no
    diagnostics_period_s: 1.0        # /diagnostics: per topic received/written, queue, write errors
    flush_period_s: 0.5              # longest span of received messages held only in memory (a SIGKILL loses it)
