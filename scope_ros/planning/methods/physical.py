"""``method: scope_physical``: gripper poses whose stable rod equilibria follow the plan."""

from scope_ros.physical import PhysicalPlanner
from scope_ros.planning.methods import base
from scope_ros.planning.methods.scope import options


class Backend(base.Backend):
    """Plans equilibria of the planner's rod; one :class:`PhysicalPlanner` per rod setting."""

    def __init__(self, planner):
        super().__init__(planner)
        self._physical = {}

    def physical(self, rod):
        """Return the planner of a job's :class:`~scope_ros.planning.settings.RodSettings`."""
        planner = self._physical.get(rod)
        if planner is None:
            planner = self._physical[rod] = PhysicalPlanner(
                self.planner, rod.subdivisions, rod.stretch_stiffness, rod.bend_stiffness,
                rod.max_tension, rod.min_stability, rod.linear_density, rod.gravity)
        return planner

    def plan(self, job):
        """
        Return the physical plan of a job; a replan starts from its ``warm_start``.

        A recovery (a cable planned again from where it came to rest off its plan, perhaps on
        another branch of the rod's equilibria) may snap at its first move, onto the plan.
        """
        return self.physical(job.settings.rod).plan(
            job.request.start, job.request.target, job.settings.num_steps,
            snap_start=job.is_recovery, **options(job))
