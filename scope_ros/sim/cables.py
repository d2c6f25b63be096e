"""The mock gripper's cable models by their ``cable_model`` parameter name."""

from scope_ros.sim.cable_model import ElasticRod, IdealCable


def mujoco_cable(shape, **options):
    """Return a :class:`scope_ros.sim.mujoco_cable.MujocoCable` (MuJoCo loads only for it)."""
    from scope_ros.sim.mujoco_cable import CableProperties, MujocoCable
    subdivisions = options.pop('subdivisions', 3)
    return MujocoCable(shape, CableProperties(**options), subdivisions)


def mujoco_air(shape, **options):
    """Return MuJoCo's cable in the air (gravity on, no table): shapes (N, 3)."""
    return mujoco_cable(shape, air=True, **options)


CABLE_MODELS = {'ideal': IdealCable, 'elastic_rod': ElasticRod, 'mujoco': mujoco_cable,
                'mujoco_air': mujoco_air}
"""Cable models by name: each takes the initial shape (N, d) and the model's options."""
