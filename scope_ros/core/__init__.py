"""
The core: shapes, requests, guides, SCOPE and its solvers, the inextensible refinement, results.

numpy, scipy, cvxpy and clarabel only (the solvers load when a plan first needs them), no ROS.
The public API::

    from scope_ros.core import plan
    result = plan(start, target, num_steps=20, guide='angle')
    if result.success:
        trajectory = result.trajectory        # (T, N, d)
"""

from scope_ros.core.instance import segment_length_bound
from scope_ros.core.planner import plan, plan_inextensible, Planner
from scope_ros.core.problem import ScopeProblem, SOLVE_PATHS
from scope_ros.core.request import PlanRequest, prepare
from scope_ros.core.result import PlanningError, PlanResult, Status
from scope_ros.core.shapes import ShapeError

__all__ = ['plan', 'plan_inextensible', 'Planner', 'PlanRequest', 'PlanResult', 'PlanningError',
           'prepare', 'ScopeProblem', 'segment_length_bound', 'ShapeError', 'SOLVE_PATHS',
           'Status']
