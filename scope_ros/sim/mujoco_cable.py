"""
A cable simulated by MuJoCo: the independent physics the planner's plans are judged on.

The planner's rod (:mod:`scope_ros.rod`) is the planner's own model; this cable is not ours. It
is MuJoCo's 1D ``flexcomp``, a discrete elastic rod (bending and twist) whose edges keep their
rest length (an inextensible cable), with ``subdivisions`` edges per segment of the planned
N-node cable. Each gripper is a mocap body that clamps its end segment of the cable (its
``subdivisions`` + 1 vertices, a rigid ``connect`` each), so node 1 sits one segment along the
left gripper's x axis, as the planner's rod and waypoints have it.

Two settings: planar and frictionless (``table=False``: the vertices slide in their plane, no
gravity; the planner's own assumptions), or lying on a table with gravity and friction
(``table=True``: an elliptic friction cone with a high impedance ratio, so that static
friction holds). Its rest shape is straight (MuJoCo's flex takes no curved rest state); the
cable is placed in its initial shape and left to settle under its clamps.
"""

import dataclasses

import numpy as np

from scope_ros.core import shapes
from scope_ros.core.poses import GripperPoses
from scope_ros.sim.cable_model import CableModel

TIMESTEP = 2e-3
"""MuJoCo's time step (s): the discrete integrator is stable here for the cables below."""

SETTLE_SPEED = 1e-4
"""A cable whose vertices all move slower than this (m/s) is at rest."""


@dataclasses.dataclass(frozen=True)
class CableProperties:
    """
    The physical cable.

    Attributes
    ----------
    bend_stiffness : float
        EI (N m^2): 0.0447 is the energy baseline's (stiff); thin cables are 1e-3 to 5e-3.
    linear_density : float
        kg/m.
    radius : float
        m (its contact with the table, and the cross-section MuJoCo derives EI from).
    damping : float
        MuJoCo's elasticity damping (s): how fast bending motion dies out.
    friction : float
        The table's sliding friction coefficient (table only).
    table : bool
        On a table with gravity and friction.
    air : bool
        In the air: gravity on, no table, no contacts, the cable free in space (its shapes
        (N, 3)). Neither: planar, frictionless, no gravity (the planner's planar model).

    """

    bend_stiffness: float = 0.0447
    linear_density: float = 0.1
    radius: float = 0.005
    damping: float = 0.03
    friction: float = 0.5
    table: bool = False
    air: bool = False

    def __post_init__(self):
        """Refuse properties no cable has."""
        for name in ('bend_stiffness', 'linear_density', 'radius'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'{name} must be positive, got {getattr(self, name)}')
        if self.damping < 0.0 or self.friction < 0.0:
            raise ValueError('damping and friction must not be negative, got '
                             f'{self.damping} and {self.friction}')
        if self.table and self.air:
            raise ValueError('a cable is on a table or in the air, not both')

    @property
    def dimension(self):
        """Return d of the cable's shapes: 3 in the air, 2 in the plane or on a table."""
        return 3 if self.air else 2


def _model_xml(length, vertices, subdivisions, cable):
    """Return the MJCF of a straight cable along x, clamped at both ends by mocap grippers."""
    rest = length / (vertices - 1)
    z = cable.radius if cable.table else 0.0
    # MuJoCo derives the bending stiffness EI from Young's modulus and a round section.
    young = cable.bend_stiffness / (np.pi * cable.radius ** 4 / 4.0)
    friction = f'{cable.friction} 0.005 0.0001'
    if cable.table:
        option = ('gravity="0 0 -9.81" cone="elliptic" impratio="20"')
        floor = f'<geom type="plane" size="10 10 0.1" friction="{friction}"/>'
        contact = (f'<contact condim="3" friction="{friction}" selfcollide="none" '
                   'solref="0.002 1"/>')
        dof = ''
    elif cable.air:
        option = 'gravity="0 0 -9.81"'
        floor = ''
        contact = '<contact contype="0" conaffinity="0" selfcollide="none"/>'
        dof = ''
    else:
        option = 'gravity="0 0 0"'
        floor = ''
        contact = '<contact contype="0" conaffinity="0"/>'
        dof = ' dof="2d"'
    # In the air the constraints are made stiffer than MuJoCo's default impedance (0.9 to
    # 0.95), which lets a hanging cable's edges shorten by 0.15 % under its own elastic forces
    # (0.9 mm over 0.6 m) and moves its shape by 0.8 mm: the judge's artefact, at the size of
    # what it judges. At 0.99 to 0.999 the edges keep their length within 0.02 %.
    stiff = ' solimp="0.99 0.999 0.001"' if cable.air else ''
    clamps = [f'<connect body1="rod_{k}" body2="gripL" anchor="0 0 0" solref="2e-4 1"{stiff}/>'
              for k in range(subdivisions + 1)]
    clamps += [f'<connect body1="rod_{vertices - 1 - k}" body2="gripR" anchor="0 0 0" '
               f'solref="2e-4 1"{stiff}/>' for k in range(subdivisions + 1)]
    return f"""<mujoco>
  <option timestep="{TIMESTEP}" {option} integrator="discrete" solver="Newton"
          iterations="50" tolerance="1e-10"/>
  <worldbody>
    {floor}
    <body name="gripL" mocap="true" pos="0 0 {z}"/>
    <body name="gripR" mocap="true" pos="{length} 0 {z}"/>
    <flexcomp name="rod" type="grid" dim="1" count="{vertices} 1 1" spacing="{rest} 1 1"
              radius="{cable.radius}" mass="{cable.linear_density * length}"
              pos="{length / 2} 0 {z}"{dof}>
      {contact}
      <edge equality="true" solref="2e-4 1"{stiff}/>
      <elasticity young="{young}" poisson="0.3" damping="{cable.damping}"/>
    </flexcomp>
  </worldbody>
  <equality>
    {chr(10).join(clamps)}
  </equality>
</mujoco>"""


ENGINE_MESSAGES = []
"""MuJoCo's warning texts since the process began (its own hook is process-wide): kept here,
not printed, so that a node logs them its own way (MujocoCable.engine_warnings)."""


def _keep(message):
    """Keep a warning of MuJoCo's (its default hook prints it to stderr and to a file)."""
    ENGINE_MESSAGES.append(str(message).strip())


def _mujoco_quaternion(quaternion):
    """Return a quaternion in ROS's order (x, y, z, w) in MuJoCo's (w, x, y, z)."""
    return np.roll(np.asarray(quaternion, dtype=float), 1)


class MujocoCable(CableModel):
    """
    A cable in MuJoCo, held by two grippers: it moves in time as the grippers do.

    Parameters
    ----------
    shape : array_like, shape (N, d)
        The cable's initial shape (d = 3 in the air, else 2); its length is the cable's. The
        cable is placed there with its grippers at the shape's end poses and left to settle.
    cable : CableProperties, optional
        The physical cable (the baseline's stiffness, planar and frictionless by default).
    subdivisions : int
        MuJoCo edges per segment of the N-node cable.

    """

    def __init__(self, shape, cable=None, subdivisions=3):
        import mujoco
        super().__init__(shape)
        mujoco.set_mju_user_warning(_keep)
        self.cable = cable or CableProperties()
        d = self.cable.dimension
        if self._shape.shape[1] != d or len(self._shape) < 3:
            raise ValueError(f'the MuJoCo cable {"in the air" if d == 3 else "in the plane"} '
                             f'takes a shape of at least 3 nodes of {d} coordinates; got a '
                             f'shape of {self._shape.shape}')
        self._mujoco = mujoco
        self.subdivisions = s = int(subdivisions)
        self.length = float(shapes.length(self._shape))
        self.vertices = (len(self._shape) - 1) * s + 1
        self.model = mujoco.MjModel.from_xml_string(
            _model_xml(self.length, self.vertices, s, self.cable))
        self.data = mujoco.MjData(self.model)
        bodies = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f'rod_{k}')
                  for k in range(self.vertices)]
        # Each vertex is a body with slide joints (x, y, and z off the plane): qpos holds its
        # offset from where the straight rest shape put it.
        self._address = np.array([self.model.jnt_qposadr[self.model.body_jntadr[b]]
                                  for b in bodies])
        self.time = 0.0
        self.place(self._shape)

    # --- the cable's state --------------------------------------------------------------------

    @property
    def nodes(self):
        """Return every MuJoCo vertex's position (V, 3)."""
        return self.data.flexvert_xpos.copy()

    @property
    def shape(self):
        """Return the cable's N nodes (N, d): every ``subdivisions``-th vertex (planar: x, y)."""
        return self.data.flexvert_xpos[::self.subdivisions, :self.cable.dimension].copy()

    @property
    def engine_warnings(self):
        """
        Return how many warnings MuJoCo raised on this cable since it was last placed.

        In some shapes MuJoCo warns that this model's inertia is close to singular (its flex
        stiffness is ill-conditioned for its preconditioner) and goes on; the count tells a
        user that it happened (the texts are in ENGINE_MESSAGES).
        """
        return int(sum(w.number for w in self.data.warning))

    @property
    def speed(self):
        """Return how fast the fastest vertex moves, in m/s."""
        return float(np.abs(self.data.qvel).max())

    def place(self, shape, settle=True):
        """Put the cable in ``shape`` (N, d), its grippers at its end poses; let it settle."""
        mujoco = self._mujoco
        shape = np.asarray(shape, dtype=float)
        d = shape.shape[1]
        fraction = np.arange(self.subdivisions) / self.subdivisions
        vertices = np.concatenate([(shape[:-1, None] + fraction[None, :, None]
                                    * np.diff(shape, axis=0)[:, None]).reshape(-1, d),
                                   shape[-1:]])
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        grid = self.data.flexvert_xpos.copy()           # the straight rest shape
        for k in range(d):
            self.data.qpos[self._address + k] = vertices[:, k] - grid[:, k]
        self._z = grid[0, 2]                            # the grippers' height: the cable's
        self.poses = GripperPoses.of(shape)
        self._hold(self.poses)
        mujoco.mj_forward(self.model, self.data)
        if settle:
            self.settle()

    def _hold(self, poses):
        """Put the grippers (MuJoCo's mocap bodies) at ``poses`` (in the plane at its z)."""
        for j in range(2):
            position = poses.positions[j]
            self.data.mocap_pos[j] = (position if len(position) == 3
                                      else [*position[:2], self._z])
            self.data.mocap_quat[j] = _mujoco_quaternion(poses.quaternions[j])

    def step(self, poses, duration):
        """
        Move the grippers linearly to ``poses`` (GripperPoses) over ``duration`` s.

        They turn the short way round as they go. Returns the shape (N, 2) at the end.
        """
        start = self.poses
        steps = max(1, int(round(duration / TIMESTEP)))
        for k in range(1, steps + 1):
            self._hold(start.interpolate(poses, k / steps))
            self._mujoco.mj_step(self.model, self.data)
        self.poses = poses
        self.time += steps * TIMESTEP
        return self.shape

    def settle(self, most=5.0):
        """Hold the grippers still until the cable is at rest (or ``most`` s); return the shape."""
        steps = int(round(most / TIMESTEP))
        for k in range(steps):
            self._mujoco.mj_step(self.model, self.data)
            # Checked every 0.1 s: the speed's own cost is small, its noise large.
            if k % 50 == 49 and self.speed < SETTLE_SPEED:
                break
        self.time += (k + 1) * TIMESTEP
        return self.shape

    # --- the mock gripper's cable model -------------------------------------------------------

    def update(self, poses, planned_shape=None, dt=0.0):
        """Move the grippers to these poses over ``dt`` s of simulated time (the plan unused)."""
        return self.step(poses, dt)
