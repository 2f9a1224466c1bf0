"""Shared helpers of the test tiers (imported by test modules; never by the project or the benchmarks).

- scenario: ``scenario_with`` edits a scenario's parsed YAML and refuses a key that is not there.
- sitl: the real processes on 127.0.0.1, UDP taps stamped with the vehicle's simulated clock, and
  ``wait_*`` helpers with simulated-time deadlines and a wall-clock guard.
- sim_bench: one simulated vehicle ticked in lockstep behind a loopback MAVLink link.
- faultrelay: a UDP relay that drops, delays, duplicates and reorders datagrams.
"""
