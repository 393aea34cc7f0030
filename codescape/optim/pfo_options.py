"""GC-PFO's options, declared once: the valid values of each choice, the paper's readings read
at run time from switches in the state, the options beyond the paper that carry a value, and
the checks of a configuration (:meth:`codescape.optim.pfo.GCPFO.validate`)."""

from __future__ import annotations

__all__ = ["CHOICES", "SWITCHES", "OPTIONS", "check_options"]

#: each string option's valid values, the literal reading first
CHOICES = {
    "cov_from": ("resampled", "evaluated"),
    "loss_scaling": ("raw", "standardize"),
    "zero_grad": ("keep", "isotropic"),
    "grad_norm": ("raw", "unit", "clip"),
    "step": ("literal", "sqrt"),
    "dead": ("keep", "reseed"),
}

#: the paper's readings, read at run time from a bool in ``state.hp`` so that the study's sweep over
#: them shares one program: (field, value, the bool's name); the options beyond the paper
#: (``grad_norm="clip"`` among them) are terms instead, compiled in only when on (``guidance.TERMS``)
SWITCHES = (("cov_from", "resampled", "cov_resampled"), ("loss_scaling", "standardize", "loss_standardize"),
            ("grad_norm", "unit", "grad_unit"), ("zero_grad", "isotropic", "zero_isotropic"))

#: the options beyond the paper with a value (on when above 0): the value is read from the state
OPTIONS = ("shrinkage", "grad_step", "chaos_trust", "selection_cov", "momentum")


def check_options(a) -> None:
    """Raise ``ValueError``, naming the valid values, for a setting of ``a`` (a GC-PFO or one
    of its subclasses) that is out of range."""
    if not a.sigma > 0:
        raise ValueError(f"sigma must be > 0, got {a.sigma}")
    if a.kappa < 0:
        raise ValueError(f"kappa must be >= 0, got {a.kappa}")
    if a.eps < 0:
        raise ValueError(f"eps must be >= 0, got {a.eps}")
    if a.particles < 2:
        raise ValueError(f"particles (per region) must be >= 2, got {a.particles}")
    if a.population is not None and a.population % a.particles:
        raise ValueError(
            f"population ({a.population}) must be a multiple of particles per region ({a.particles})"
        )
    for k, valid in CHOICES.items():
        if getattr(a, k) not in valid:
            raise ValueError(f"{k} must be one of {valid}, got {getattr(a, k)!r}")
    if not 0 <= a.shrinkage <= 1:
        raise ValueError(f"shrinkage must lie in [0, 1] (the isotropic share of the step), got {a.shrinkage}")
    if not a.grad_step >= 0:
        raise ValueError(f"grad_step must be >= 0 (0: off), got {a.grad_step}")
    if not a.uses_grad and a.grad_step:
        raise ValueError(f"{a.name} uses no gradients: grad_step must be 0, got {a.grad_step}")
    if a.trust is not None and not a.trust > 0:
        raise ValueError(f"trust must be > 0 (box units) or None (off), got {a.trust}")
    if not (a.chaos_trust >= 0 and a.momentum >= 0 and 0 <= a.selection_cov <= 1):
        raise ValueError("chaos_trust and momentum must be >= 0 and selection_cov in [0, 1] (0: off); got "
                         f"{a.chaos_trust}, {a.momentum}, {a.selection_cov}")
    if not a.uses_grad and (a.chaos_trust or a.momentum):
        raise ValueError(f"{a.name} uses no gradients: chaos_trust and momentum must be 0")
