"""``method: scope``: SCOPE's convex problem (the paper's method), certified."""

from scope_ros.planning.methods import base

QUICK_SIZE = 900
"""Largest N x T at which a ``scope`` plan is quick: the closed form takes 0.1 ms, and even the
conic path stays near 20 ms."""


def options(job):
    """Return :meth:`scope_ros.core.Planner.plan`'s keyword arguments for a job."""
    scope = job.settings.scope
    return {'guide': scope.guide, 'w_smooth': scope.w_smooth, 'w_guide': scope.w_guide,
            'cable_length': job.request.cable_length, 'time_limit': job.settings.time_limit,
            'warm_start': job.warm_start}


class Backend(base.Backend):
    """Plans with SCOPE's convex problem."""

    def quick(self, job):
        """Tell whether the plan is small enough to be solved on the caller's thread."""
        return job.settings.num_steps * len(job.request.start) <= QUICK_SIZE

    def plan(self, job):
        """Return SCOPE's plan of a job."""
        return self.planner.plan(job.request.start, job.request.target, job.settings.num_steps,
                                 **options(job))
