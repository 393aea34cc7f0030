"""Co-design tasks: design spaces, the task interface, the registry, the physics engines."""

from . import mass_spring
from .base import Task, custom, make, names, register
from .locomotion import LocomotionConfig, LocomotionTask, lattice_robot, locomotion_design_space
from .manipulation import ManipulationConfig, ManipulationTask
from .space import DesignSpace

__all__ = [
    "DesignSpace",
    "Task",
    "custom",
    "make",
    "names",
    "register",
    "mass_spring",
    "LocomotionConfig",
    "LocomotionTask",
    "lattice_robot",
    "locomotion_design_space",
    "ManipulationConfig",
    "ManipulationTask",
]
