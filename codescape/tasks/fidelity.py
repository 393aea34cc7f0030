"""Time-step fidelities: the paper's step and the converged one, asked for by name.

``make(name, fidelity="converged")`` (:mod:`codescape.tasks.registry`) simulates the same span of time as
``fidelity="paper"`` (the configuration as written) at ``dt / k``, with ``k`` the
factor at which the convergence rule of :mod:`codescape.study.convergence` was
measured to hold for the task (:data:`CONVERGED`; ``docs/physics-locomotion.md`` and
``docs/physics-manipulation.md`` have the tables). A refinement (:func:`codescape.tasks.refined`) changes the time step, the step count and
whatever is counted in steps; every other setting is the caller's.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FIDELITIES", "CONVERGED", "Converged"]

#: the fidelities ``make`` accepts
FIDELITIES = ("paper", "converged")


@dataclass(frozen=True)
class Converged:
    """A task's converged time step ``dt / factor`` and the rule's verdict there.

    ``holds`` is False where no measured step satisfies the rule for every optimiser:
    then ``factor`` is the measured step at which the most designs hold (the rule's
    own fallback, :func:`codescape.study.convergence.converged_step`).
    """

    factor: int
    holds: bool


#: Measured by the laptop study's convergence part (``docs/results/laptop``: every algorithm
#: searching at dt, dt / 2 and dt / 4, seeds 0-2, each best checked four times finer);
#: ``tests/test_fidelity.py`` checks this table against the committed store's verdicts.
CONVERGED = {
    "locomotion_84": Converged(4, False),
    "locomotion_155": Converged(4, False),
    "manipulation_216": Converged(4, True),
    "manipulation_320": Converged(1, True),
}
