"""codescape's own GC-PFO variants: named presets of the options beyond the paper.

``gc-pfo+`` is :class:`~codescape.optim.pfo.GCPFO` with other defaults, frozen from a
tuning sweep on seeds 0-4 alone (the laptop scale's settings and budgets; the rule: the
largest mean margin over each task's best tuned baseline). ``gc-pfo++`` adds the three options
of ``optim/guidance.py``, chosen by the same rule at the budgets it is reported at (25,000
evaluations on the locomotion tasks, then the two finalists at 50,000; the laptop sizes on
manipulation). ``docs/study.md`` tells how; a study's held-out part reports both on seeds no
selection saw. ``gc-pfo`` stays the paper's literal algorithm. Every default can still be
overridden like any option.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .registry import register
from .pfo import GCPFO

__all__ = ["GCPFOPlus", "GCPFOPlusPlus"]


@register
@dataclass(frozen=True)
class GCPFOPlus(GCPFO):
    """GC-PFO+ (codescape's variant; module docstring): the candidate ``drift-3.0`` of the
    tuning sweep, the largest mean margin over the four tasks' best tuned baselines on the
    tuning seeds (-8.0%; ``docs/study.md``). Its defaults:

    * ``loss_scaling="standardize"``: the resampling weights see each region's losses
      standardised, so that losses 0.1 apart still select;
    * ``shrinkage=1.0``: PFO's isotropic step (the gradient covariance does not shape it);
    * ``grad_step=3.0``: each particle also moves along its own negative unit gradient, by
      3 x the region's gradient agreement x ``sigma sqrt(n)``: the structure it exploits is
      the gradients' direction, as far as the region's gradients agree;
    * ``dead="reseed"``: a region with no usable gradient restarts from the best particles.
    """

    name: ClassVar[str] = "gc-pfo+"
    role: ClassVar[str] = "variant"
    label: ClassVar[str] = "GC-PFO+ (codescape)"
    colour: ClassVar[str] = "tab:cyan"
    in_study: ClassVar[bool] = True
    rank: ClassVar[float] = 4
    loss_scaling: str = "standardize"
    shrinkage: float = 1.0
    grad_step: float = 3.0
    dead: str = "reseed"


@register
@dataclass(frozen=True)
class GCPFOPlusPlus(GCPFOPlus):
    """GC-PFO++ (codescape's second variant; module docstring): the candidate ``all`` of its
    tuning, ``gc-pfo+`` with the three options of ``optim/guidance.py``, the larger mean margin
    of the two finalists over the best reference on the tuning seeds (locomotion at 50,000;
    ``docs/study.md``). Its defaults beyond ``gc-pfo+``'s:

    * ``selection_cov=0.2``: each region learns a diagonal covariance from its survivors at rate
      0.2 (Sep-CMA-ES's rank-mu update), which shapes its isotropic step;
    * ``chaos_trust=1.0``: a region's gradients weigh ``agreement / tail`` in its step and its
      drift, so it follows them where they agree and no one of them dominates;
    * ``momentum=0.02``: each particle carries Adam moments of its own gradient through the
      resampling and moves at most 0.02 box units per coordinate along them.
    """

    name: ClassVar[str] = "gc-pfo++"
    role: ClassVar[str] = "variant"
    label: ClassVar[str] = "GC-PFO++ (codescape)"
    colour: ClassVar[str] = "teal"
    rank: ClassVar[float] = 5
    selection_cov: float = 0.2
    chaos_trust: float = 1.0
    momentum: float = 0.02
