"""usv-sim: a SITL vessel that speaks MAVLink as ArduPilot Rover does (modes, parameters, commands,
guided setpoints, missions, telemetry), over hull models (unicycle, otter) in water with current and
wind, with simulated sensors.

May import: usv_common only, so it stays a stand-in for a real autopilot.
"""
