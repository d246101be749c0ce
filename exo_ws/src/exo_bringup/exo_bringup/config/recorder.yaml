# exo_bringup recorder parameters (the `recorder` node and exo_bringup.bag). The default topics are
# everything the suite publishes; a topic that is not there yet is subscribed when it appears.
/**:
  ros__parameters:
    output: out/bag                  # bag directory (must not exist yet)
    topics: [/exo/reference, /exo/gait_state, /exo/motor_commands, /exo/motor_states, /joint_states,
             /diagnostics]
    discovery_period_s: 0.5          # how often the graph is searched for configured topics not yet recorded
