"""The SITL launcher, ``usv-sitl``: starts a ground station, an onboard process and a usv-sim per vessel
on 127.0.0.1 from a scenario file, watches them, and scores the run from its tlogs.

May import: usv_common, groundstation, simulation, analysis, usv_cli.  Nothing imports it.
"""
