"""
The energy-based baseline (Almaghout et al.): the rod driven through intermediate profiles.

Uses :mod:`scope_ros.rod`; returns :class:`scope_ros.core.PlanResult` like every method.
"""

from scope_ros.baseline.energy_method import plan, solve

__all__ = ['plan', 'solve']
