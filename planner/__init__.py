"""The planner: the improved dynamic window approach (eqs. 15-21), the route around obstacles, the
navigator that combines them, and the rules of the road (COLREGs) for the formation as one vessel.

Pure functions of (state, inputs, params).  May import: usv_common only.
"""
