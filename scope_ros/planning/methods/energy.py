"""``method: energy``: the energy-based baseline the paper compares with (planar)."""

from scope_ros import baseline
from scope_ros.planning.methods import base


class Backend(base.Backend):
    """
    Plans with the baseline: its own rod and profiles.

    SCOPE's guide and weights and a warm start mean nothing to it; the time limit bounds it.
    """

    def plan(self, job):
        """Return the baseline's plan of a job."""
        return baseline.plan(job.request.start, job.request.target, job.settings.num_steps,
                             time_limit=job.settings.time_limit)
