"""What every method's backend is: built with the SCOPE planner the backends share."""


class Backend:
    """
    A method's backend: ``plan(request, settings, warm_start) -> PlanResult``.

    Parameters
    ----------
    planner : scope_ros.core.Planner
        SCOPE's built problems, shared by every backend of a registry.

    """

    def __init__(self, planner):
        self.planner = planner

    def quick(self, request, settings):
        """Tell whether a plan is quick enough for the caller's thread: not by default."""
        return False

    def plan(self, request, settings, warm_start=None):
        """Return the plan of a request (a :class:`scope_ros.core.PlanResult`)."""
        raise NotImplementedError
