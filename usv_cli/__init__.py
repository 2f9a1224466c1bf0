"""The operator's command line, ``usv-gs``: run the ground station, talk to a running one (status,
shape, scale, goto, hold, resume, abort, release), simulate, plot, compare and document parameters.

May import: every package but sitl.
"""
