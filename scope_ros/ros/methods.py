"""The planning methods the planner node offers, by their ``method`` parameter name (no ROS)."""

from scope_ros import baseline
from scope_ros.core.planner import Planner
from scope_ros.physical import PhysicalPlanner

METHODS = ('scope', 'scope_inextensible', 'scope_physical', 'energy')
"""``scope``: SCOPE's convex problem; ``scope_inextensible``: SCOPE refined to exact segment
lengths; ``scope_physical``: gripper poses whose rod equilibria follow the refined plan (planar);
``energy``: the energy-based baseline (planar; seconds per plan)."""

PLANAR_METHODS = ('scope_physical', 'energy')
"""Methods whose rod model is planar."""

QUICK_SIZE = 900
"""Largest N x T at which a ``scope`` plan is quick: the closed form takes 0.1 ms, and even the
conic path stays near 20 ms."""


class Methods:
    """
    Plans a :class:`scope_ros.ros.worker.Job` with the method its settings name.

    Attributes
    ----------
    planner : scope_ros.core.Planner
        SCOPE's built problems, kept between plans.

    """

    def __init__(self):
        self.planner = Planner()
        self._physical = {}

    def physical(self, settings):
        """Return the scope_physical planner of a job's settings (its rod and limits)."""
        key = (settings.rod_subdivisions, settings.stretch_stiffness, settings.bend_stiffness,
               settings.max_tension, settings.min_stability)
        planner = self._physical.get(key)
        if planner is None:
            planner = self._physical[key] = PhysicalPlanner(self.planner, *key)
        return planner

    def quick(self, job):
        """
        Tell whether a job is solved fast enough to be solved on the executor's thread.

        Handing a job to the solver thread and its plan back costs a millisecond or two of
        thread switches: more than a small SCOPE plan takes.
        """
        return (job.settings.method == 'scope'
                and job.settings.num_steps * len(job.request.start) <= QUICK_SIZE)

    def solve(self, job):
        """Return the job's :class:`scope_ros.core.PlanResult`."""
        settings, request = job.settings, job.request
        if settings.method == 'energy':
            return baseline.plan(request.start, request.target, settings.num_steps)
        options = {'guide': settings.guide, 'w_smooth': settings.w_smooth,
                   'w_guide': settings.w_guide, 'cable_length': request.cable_length,
                   'time_limit': settings.solver_time_limit or None,
                   'warm_start': job.warm_start}
        if settings.method == 'scope_physical':
            return self.physical(settings).plan(
                request.start, request.target, settings.num_steps, **options)
        if settings.method == 'scope_inextensible':
            # Its last iterate even where it stops short: the session sends it, with a WARN,
            # when it is within segment_tolerance of exact (Session.refusal).
            return self.planner.plan_inextensible(request.start, request.target,
                                                  settings.num_steps, keep_last=True,
                                                  **options)
        return self.planner.plan(request.start, request.target, settings.num_steps, **options)
