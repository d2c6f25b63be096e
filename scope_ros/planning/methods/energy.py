"""``method: energy``: the energy-based baseline the paper compares with (planar)."""

from scope_ros import baseline
from scope_ros.planning.methods import base


class Backend(base.Backend):
    """
    Plans with the baseline: its own rod and profiles.

    SCOPE's guide and weights and a warm start mean nothing to it; the time limit bounds it.
    """

    def plan(self, request, settings, warm_start=None):
        """Return the baseline's plan of a request."""
        return baseline.plan(request.start, request.target, settings.num_steps,
                             time_limit=settings.time_limit)
