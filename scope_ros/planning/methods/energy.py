"""``method: energy``: the energy-based baseline the paper compares with; in space, hanging."""

from scope_ros import baseline
from scope_ros.baseline import energy3d
from scope_ros.planning.methods import base


class Backend(base.Backend):
    """
    Plans with the baseline: its own rod and profiles.

    SCOPE's guide and weights and a warm start mean nothing to it; the time limit bounds it.
    In the plane its rod is the paper's; in space the hanging rod of the planner's rod
    settings (their EI, EA, weight and gravity).
    """

    def plan(self, job):
        """Return the baseline's plan of a job."""
        if job.request.start.shape[1] == 3:
            rod = job.settings.rod
            return energy3d.plan(job.request.start, job.request.target, job.settings.num_steps,
                                 rod.bend_stiffness, rod.linear_density, gravity=rod.gravity,
                                 stretch_stiffness=rod.stretch_stiffness,
                                 time_limit=job.settings.time_limit)
        return baseline.plan(job.request.start, job.request.target, job.settings.num_steps,
                             time_limit=job.settings.time_limit)
