"""Analysis of runs: formation metrics, metrics from tlogs, encounter classification, CSV records,
plots and seed sweeps.

May import: usv_common, onboard, planner, groundstation, simulation.  Not sitl or usv_cli; matplotlib
only inside the plotting functions (it is an optional extra).
"""
