"""``method: scope_inextensible``: SCOPE, then convex refinements to exact segment lengths."""

from scope_ros.planning.methods import base
from scope_ros.planning.methods.scope import options


class Backend(base.Backend):
    """Plans SCOPE refined until every segment has its rest length."""

    def plan(self, job):
        """
        Return the refined plan, or its last iterate where the refinement stops short.

        The closed loop sends a plan that stopped short with a WARN when it is within
        ``segment_tolerance`` of exact, and refuses it beyond (``Capabilities.keeps_inexact``).
        """
        return self.planner.plan_inextensible(job.request.start, job.request.target,
                                              job.settings.num_steps, keep_last=True,
                                              **options(job))
