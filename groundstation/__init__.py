"""The flight-critical ground station: the formation reference point (eq. 3), shape and scale changes
(eqs. 4-6, 13-14), the goal guidance over the planner, formation adaptation, the fleet and GCS links,
the control link for operators, the mission (mission.py: phases, schedule and operator commands as a pure
step shared with the lockstep), and the process loop that performs it over the links.

May import: usv_common, onboard (its parameter and message types), planner.  Never the simulator
(simulation), analysis, the SITL launcher (sitl) or the operator CLI (usv_cli); the one exception is the
scenario file's hull section, sim_vehicle.hull.HullParams.  tests/unit/test_architecture.py checks it.
"""
