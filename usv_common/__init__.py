"""What every process shares: messages, the virtual structure, parameters, geometry, the clock, the
scheduler, errors and the MAVLink fleet link (usv_common.mavlink; its protocol ids in
usv_common.mavlink.ids).

May import: the standard library, numpy, pyyaml, pymavlink, pyserial.  Nothing of the project's other
packages: they all import it.
"""
