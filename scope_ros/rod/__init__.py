"""The elastic rod: energy, gradient and quasi-static equilibrium (numpy and scipy only)."""

from scope_ros.rod.energy import BEND_STIFFNESS, RodModel, STRETCH_STIFFNESS
from scope_ros.rod.equilibrium import relax

__all__ = ['BEND_STIFFNESS', 'RodModel', 'STRETCH_STIFFNESS', 'relax']
