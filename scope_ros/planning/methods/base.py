"""What every method's backend is: built with the SCOPE planner the backends share."""


class Backend:
    """
    A method's backend: ``plan(job) -> PlanResult``, one call shape for every method.

    Parameters
    ----------
    planner : scope_ros.core.Planner
        SCOPE's built problems, shared by every backend of a registry.

    """

    def __init__(self, planner):
        self.planner = planner

    def quick(self, job):
        """Tell whether a plan is quick enough for the caller's thread: not by default."""
        return False

    def plan(self, job):
        """
        Return the plan of a :class:`~scope_ros.planning.worker.Job`.

        Its request, settings, warm start (a replan's) and whether it is a recovery are all
        there; each method takes what it uses. Returns a :class:`scope_ros.core.PlanResult`.
        """
        raise NotImplementedError
