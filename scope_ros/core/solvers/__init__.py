"""
SCOPE's solve paths: one interface, one module each.

Every path implements :class:`~scope_ros.core.solvers.base.SolvePath`, ``solve(instance,
start) -> PathOutcome``; :class:`scope_ros.core.problem.ScopeProblem` chooses among them and
certifies what they answer (:mod:`scope_ros.core.certificate`). A new path is a module here
with one such class, named in :data:`scope_ros.core.problem.PATHS` (docs/architecture.md).
"""

from scope_ros.core.solvers.base import ColdStart, PathOutcome, SolvePath, Start, WarmStart

__all__ = ['ColdStart', 'PathOutcome', 'SolvePath', 'Start', 'WarmStart']
