"""
A plan's waypoints going out, one step per slot, and a replan taking over the slots it has left.

A stream sends waypoint k at ``stamp + k * step``; a replan's step 0 is the slot the grippers
were heading for when it was queued, so the stream goes on in its own slots without a jump.
"""

import dataclasses

import numpy as np
from scope_ros.core.poses import GripperPoses


@dataclasses.dataclass(frozen=True)
class Waypoint:
    """One step's waypoints: the step, when it is due (ns), both grippers' poses."""

    step: int
    due_ns: int
    poses: GripperPoses


@dataclasses.dataclass(frozen=True)
class Slot:
    """Where a replan of a streaming plan begins: the slot of its step 0, and its steps."""

    step0_due_ns: int
    num_steps: int


@dataclasses.dataclass
class Stream:
    """
    A plan's gripper poses going out one step per slot.

    Attributes
    ----------
    poses : GripperPoses
        The grippers' planned poses, (T, 2, d).
    stamp_ns : int
        The plan's stamp: step k is due at ``stamp_ns + k * step_ns``.
    step_ns : int
        The slot length (ns).
    job : scope_ros.planning.worker.Job
        The job whose plan streams.
    generation : int
        Counts the plans of requests; replans keep their plan's.
    next_step : int
        The next step to send.
    fresh : bool
        Whether a replan replaced the poses since the last waypoint went out.

    """

    poses: GripperPoses
    stamp_ns: int
    step_ns: int
    job: object
    generation: int
    next_step: int = 0
    fresh: bool = False

    @classmethod
    def of(cls, result, job, stamp_ns, generation):
        """Return the stream of a plan stamped ``stamp_ns``."""
        return cls(GripperPoses.of(result.trajectory), int(stamp_ns),
                   int(round(job.settings.step_duration * 1e9)), job, generation)

    @property
    def steps(self):
        """Return T, the plan's steps."""
        return len(self.poses)

    @property
    def done(self):
        """Tell whether every step has gone out."""
        return self.next_step >= self.steps

    @property
    def sent(self):
        """Return the poses the grippers were sent to last (step 0's before any went out)."""
        return self.poses[max(self.next_step - 1, 0)]

    def due_ns(self, step):
        """Return when a step is due (ns)."""
        return self.stamp_ns + step * self.step_ns

    def take(self):
        """Return the next :class:`Waypoint` and move on."""
        k = self.next_step
        self.next_step, self.fresh = k + 1, False
        return Waypoint(k, self.due_ns(k), self.poses[k])

    @property
    def replannable(self):
        """
        Tell whether a replan now is worth it.

        Not before the first waypoint, not while a replan's poses have not gone out yet, and
        not with one step to go.
        """
        return not self.fresh and self.next_step > 0 and self.steps - self.next_step >= 2

    def reached(self, trajectory, seen):
        """
        Return the step the cable is at: of the last two sent, the one nearer ``seen`` (N, d).

        The grippers head for the last waypoint sent; a driver that reaches each waypoint by
        its due time has the cable there, one that moves to it once it is sent (as the mock
        gripper does) one step behind. The shape seen tells which.
        """
        steps = range(max(self.next_step - 2, 0), self.next_step)
        distances = [np.linalg.norm(trajectory[k] - seen, axis=-1).mean() for k in steps]
        return steps[int(np.argmin(distances))]

    def replan_slot(self, step):
        """Return the :class:`Slot` of a replan from planned step ``step``: the steps left."""
        return Slot(self.due_ns(step), self.steps - step)

    def replace(self, result, replan):
        """
        Stream a replan's poses from the next slot on; return whether it was in time.

        The replan's step 0 is due at ``replan.step0_due_ns``; its step for the next slot is the
        one due then. A replan finished after its last step's slot is not used.
        """
        due_next = self.due_ns(self.next_step)
        next_step = int(round((due_next - replan.step0_due_ns) / self.step_ns))
        if next_step >= len(result.trajectory):
            return False
        self.poses = GripperPoses.of(result.trajectory)
        self.stamp_ns, self.next_step, self.fresh = replan.step0_due_ns, next_step, True
        return True
