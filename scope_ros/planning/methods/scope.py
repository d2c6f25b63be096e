"""``method: scope``: SCOPE's convex problem (the paper's method), certified."""

from scope_ros.planning.methods import base

QUICK_SIZE = 900
"""Largest N x T at which a ``scope`` plan is quick: the closed form takes 0.1 ms, and even the
conic path stays near 20 ms."""


def options(request, settings, warm_start):
    """Return :meth:`scope_ros.core.Planner.plan`'s keyword arguments for a job."""
    scope = settings.scope
    return {'guide': scope.guide, 'w_smooth': scope.w_smooth, 'w_guide': scope.w_guide,
            'cable_length': request.cable_length, 'time_limit': settings.time_limit,
            'warm_start': warm_start}


class Backend(base.Backend):
    """Plans with SCOPE's convex problem."""

    def quick(self, request, settings):
        """Tell whether the plan is small enough to be solved on the caller's thread."""
        return settings.num_steps * len(request.start) <= QUICK_SIZE

    def plan(self, request, settings, warm_start=None):
        """Return SCOPE's plan of a request."""
        return self.planner.plan(request.start, request.target, settings.num_steps,
                                 **options(request, settings, warm_start))
