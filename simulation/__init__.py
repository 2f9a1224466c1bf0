"""Simulation without processes: the lockstep run of the whole fleet (ground station, onboard nodes and
hull models in one loop, deterministic for a seed) and the DWA comparisons with a reference planner.

May import: usv_common, onboard, planner, groundstation, sim_vehicle.  Not analysis, sitl or usv_cli.
"""
