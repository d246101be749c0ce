# Drive profile: the exo motor-reduction module (our firmware; exo_module_sim emulates it).
# What each key means: exo_can_driver/drive_profile.py. Object indices in hex.
eds_file: exo_module.eds          # in the package's config/
identity: {vendor_id: 0x00000000, product_code: 0x00004558}   # 0x1018:1/2, checked at boot
mapping: {rpdo: remap, tpdo: remap}   # the driver writes the maps below (the drive's own if it refuses)
pdos:
  RPDO1: [0x6040, 0x6071, 0x607A]     # controlword, target torque, target position (every SYNC)
  TPDO1: [0x6041, 0x6064, 0x6044]     # statusword, position actual, vl velocity actual (every SYNC)
  TPDO2: [0x6077, 0x2000, 0x603F]     # torque actual, temperature, error code (every tpdo2_divider-th SYNC)
velocity: 0x6044                  # INTEGER16 motor rpm: TPDO1 stays one 8-byte frame
temperature: {index: 0x2000, scale_c: 0.1}    # motor temperature in 0.1 degC (manufacturer object)
host_silence: [rpdo_event_timer, heartbeat_consumer, 0x2001]   # 0x2001: our firmware's command timeout (ms)
partial_start: false              # a module that fails to boot: no module is enabled
