"""
``method: scope_physical``: SCOPE's shapes as equilibria of the elastic rod.

Uses :mod:`scope_ros.core` (the reference plan) and :mod:`scope_ros.rod` (the equilibria);
returns :class:`scope_ros.core.PlanResult` like every method.
"""

from scope_ros.physical.planner import PhysicalPlanner

__all__ = ['PhysicalPlanner']
