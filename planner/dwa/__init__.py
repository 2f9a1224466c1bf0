"""The dynamic window approach (section 3.3.2, eqs. 15-21) on the formation reference point.

The formation is planned as one vessel of radius ``body_radius_m`` centred on the reference point.  A
command (v, omega) is sampled over the window V = Vm ∩ Vd ∩ Va (eqs. 16-19), each sample is rolled out
with eq. (15) over the horizon, and the admissible samples are scored with eq. (20) (heading, the
"original") or eq. (21) (goal distance, the "improved"), both plus the clearance and velocity terms.

Frame: x north (m), y east (m), yaw clockwise from north (rad), turn rate positive clockwise.

One module per part, each stating the decisions the paper leaves open that it takes (the loop
reference in ``simulation/dwa_reference.py`` takes exactly the same ones, one sample, step and obstacle
at a time):

- ``params``: DwaParams, DwaState, DwaResult and the input check;
- ``window``: the dynamic window (eqs. 16-17), the goal braking cap, admissibility (eq. 18, the rim);
- ``rollout``: trajectory prediction (eq. 15) and clearance;
- ``critics``: the evaluation terms (eqs. 20-21), each a named critic, chosen by table;
- ``plan``: the DWA step, dwa_plan, with its tie and no-admissible rules.

Pure functions of (state, goal, obstacles, params).  Imports only usv_common and numpy.
"""
from planner.dwa.critics import CLEARANCE, GOAL_CRITICS, GOAL_DISTANCE, HEADING, VELOCITY, Critic, Samples
from planner.dwa.params import (EVALUATIONS, OBSTACLE_COLUMNS, DwaInputError, DwaParams, DwaResult, DwaState,
                                check_inputs)
from planner.dwa.plan import DwaEvaluation, dwa_evaluate, dwa_plan
from planner.dwa.rollout import point_clearance
from planner.dwa.window import Window, dynamic_window, sample_grid

__all__ = ["CLEARANCE", "EVALUATIONS", "GOAL_CRITICS", "GOAL_DISTANCE", "HEADING", "OBSTACLE_COLUMNS", "VELOCITY",
           "Critic", "DwaEvaluation", "DwaInputError", "DwaParams", "DwaResult", "DwaState", "Samples", "Window",
           "check_inputs", "dwa_evaluate", "dwa_plan", "dynamic_window", "point_clearance", "sample_grid"]
