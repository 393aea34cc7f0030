"""Co-design tasks: design spaces, the task interface, the registry, the four paper tasks."""

from .base import Task, TaskInfo, confirm, custom
from .fidelity import CONVERGED, FIDELITIES, Converged
from .registry import config_class, config_keys, from_record, make, names, refinable, refined, register
from .locomotion import LocomotionConfig, LocomotionRollout, LocomotionTask, lattice_robot, locomotion_design_space
from .manipulation import ManipulationConfig, ManipulationRollout, ManipulationTask
from .space import DesignSpace
from .stability import Stability, stability

__all__ = [
    "DesignSpace",
    "Task",
    "TaskInfo",
    "custom",
    "confirm",
    "stability",
    "Stability",
    "make",
    "from_record",
    "names",
    "register",
    "config_keys",
    "config_class",
    "refined",
    "refinable",
    "FIDELITIES",
    "CONVERGED",
    "Converged",
    "LocomotionConfig",
    "LocomotionTask",
    "LocomotionRollout",
    "lattice_robot",
    "locomotion_design_space",
    "ManipulationConfig",
    "ManipulationTask",
    "ManipulationRollout",
]
