# usv-onboard on a boat's companion computer (e.g. a Raspberry Pi wired to an ArduPilot
# Rover autopilot in boat frame on TELEM2).  Copy to /etc/usv-onboard/onboard.yaml,
# set `vessel` (system id = vessel + 1: set the autopilot's SYSID_THISMAV to match) and
# the ground station's address, then check the link with
#   usv-onboard /etc/usv-onboard/onboard.yaml --check
vessel: 0
# the autopilot: serial device and baud rate (SERIAL2_PROTOCOL = 2 (MAVLink 2), SERIAL2_BAUD = 921)
vehicle: /dev/serial0,921600
# the ground station over the fleet's IP radio/mesh network (point to point: the ground station forwards
# states); on a shared medium every vessel hears every packet once, nothing forwarded:
#   serial:/dev/ttyUSB0:57600 (SiK/RFD900x radio), udpbcast:192.168.50.255:14600,
#   mcast:239.255.50.1:14600[:IFACE_ADDR] (IP mesh radio), udpmesh:HOST:PORT (a repeating hub)
fleet: udpout:192.168.50.1:14600
# the per-fleet signing key (usv-gs keygen FILE on the ground station, copied here, mode 0600)
key_file: /etc/usv-onboard/fleet.key
setting: default
params:
  # the vessel's real limits: commands never exceed these
  vessel: {max_speed_m_s: 2.0, max_yaw_rate_rad_s: 0.5, max_accel_m_s2: 0.5, max_decel_m_s2: 1.0, hull_radius_m: 0.6}
  node: {rate_hz: 20.0, broadcast_timeout_s: 1.0, fix_timeout_s: 1.0}
  # capacity: the fleet radio's, the same on every vessel and the ground station (README: Airtime):
  # none (these rates as they are), bytes per second ('5760', quoted) or a preset (sik57, sik250, mesh)
  link: {state_rate_hz: 2.0, telemetry_rate_hz: 20.0, gcs_rate_hz: 1.0, capacity: none}
