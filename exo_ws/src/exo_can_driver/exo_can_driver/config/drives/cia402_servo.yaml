# Drive profile: a typical CiA 402 servo drive -- standard objects only (no manufacturer objects,
# no temperature), a fixed TPDO mapping read from the drive and checked, the RPDO remapped.
# What each key means: exo_can_driver/drive_profile.py. Object indices in hex.
eds_file: cia402_servo.eds        # in the package's config/
identity: {vendor_id: 0x000001A3, product_code: 0x00402001}   # 0x1018:1/2, checked at boot
mapping: {rpdo: remap, tpdo: fixed}
pdos:
  RPDO1: [0x6040, 0x6071, 0x607A]     # controlword, target torque, target position (every SYNC)
# the drive's fixed maps (cia402_servo.eds): TPDO1 statusword + position actual, TPDO2 velocity
# actual + torque actual; both are then sent on every SYNC
velocity: 0x606C                  # INTEGER32 increments/s of the output
temperature: null                 # the drive reports none
host_silence: [rpdo_event_timer, heartbeat_consumer]
partial_start: false
