"""The process on each vessel's companion computer: the virtual leader (eqs. 7-10), the speed law and
heading PI (eqs. 22-26), the mode and authority decision, the drift observer, and the link to the
vessel's autopilot.

May import: usv_common only.  It runs on small computers: stdlib, numpy, pymavlink, pyserial, pyyaml.
"""
