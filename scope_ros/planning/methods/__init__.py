"""
The planning methods, as types: what each can do, and one signature to plan with any of them.

Every method is a :class:`Method` (the ``method`` parameter's value parses to one) carrying its
:class:`Capabilities`, and a backend module of its own in this folder with one class: built once
with the SCOPE planner the backends share (its built problems), it answers ``plan(request,
settings, warm_start) -> PlanResult`` and ``quick(request, settings) -> bool``. :class:`Methods`
is the registry that builds each backend when first asked and keeps it (as qpsolvers keeps its
solver backends by name). Nothing outside this package tells methods apart by name.

A new method: a module here with its ``Backend``, a :class:`Method` member and its row of
:data:`CAPABILITIES`; the node and the closed loop need no change.
"""

import dataclasses
import enum

from scope_ros.core.planner import Planner
from scope_ros.planning.methods import energy, inextensible, physical, scope


@dataclasses.dataclass(frozen=True)
class Capabilities:
    """
    What a method can do.

    Attributes
    ----------
    dimensions : frozenset of int
        The planning dimensions it plans in (2: the plane, 3: space).
    physical : bool
        Its shapes are equilibria of the planner's rod under planned gripper poses, so a cable
        that follows the grippers takes them: a running plan can be watched, and the end of
        a plan servoed with the rod's Jacobian.
    keeps_inexact : bool
        A plan that stops short of exact segment lengths is still a plan (sent with a WARN
        within ``segment_tolerance``).
    backend : type
        The backend class (of its module in this package).

    """

    dimensions: frozenset
    physical: bool
    keeps_inexact: bool
    backend: type


class Method(enum.Enum):
    """A planning method, by the ``method`` parameter's value."""

    SCOPE = 'scope'
    """SCOPE's convex problem, certified; a closed form where no cone binds."""
    INEXTENSIBLE = 'scope_inextensible'
    """SCOPE, then convex refinements until every segment has its rest length."""
    PHYSICAL = 'scope_physical'
    """Gripper poses whose stable rod equilibria follow the refined plan: on a table in the
    plane, hanging under gravity in space."""
    ENERGY = 'energy'
    """The energy-based baseline of the paper's comparison (in space: under gravity; seconds
    per plan)."""

    @property
    def capabilities(self):
        """Return the method's :class:`Capabilities`."""
        return CAPABILITIES[self]

    def plans_in(self, dimension):
        """Tell whether the method plans in ``dimension`` (2 or 3)."""
        return dimension in self.capabilities.dimensions


SPACE = frozenset({2, 3})

CAPABILITIES = {
    Method.SCOPE: Capabilities(SPACE, False, False, scope.Backend),
    Method.INEXTENSIBLE: Capabilities(SPACE, False, True, inextensible.Backend),
    Method.PHYSICAL: Capabilities(SPACE, True, False, physical.Backend),
    Method.ENERGY: Capabilities(SPACE, False, False, energy.Backend),
}
"""Every method's capabilities: dimensions, physical, keeps_inexact, backend."""


class Methods:
    """
    The registry: plans a :class:`~scope_ros.planning.worker.Job` with its settings' method.

    Attributes
    ----------
    planner : scope_ros.core.Planner
        SCOPE's built problems, kept between plans and shared by every backend.

    """

    def __init__(self, planner=None):
        self.planner = planner or Planner()
        self._backends = {}

    def backend(self, method):
        """Return the backend of a :class:`Method`, built on first use."""
        backend = self._backends.get(method)
        if backend is None:
            backend = self._backends[method] = method.capabilities.backend(self.planner)
        return backend

    def quick(self, job):
        """
        Tell whether a job is solved fast enough to be solved on the executor's thread.

        Handing a job to the solver thread and its plan back costs a millisecond or two of
        thread switches: more than a small SCOPE plan takes.
        """
        return self.backend(job.settings.method).quick(job)

    def solve(self, job):
        """Return the job's :class:`scope_ros.core.PlanResult`."""
        return self.backend(job.settings.method).plan(job)
