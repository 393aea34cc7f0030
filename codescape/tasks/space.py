"""Design spaces: physical bounds, parameter names, morphology/control groups.

Search always works in the normalised box ``[-1, 1]^n``; ``to_physical`` and
``from_physical`` map between the box and physical units with one affine map per
coordinate: ``p = lower + (x + 1) / 2 * (upper - lower)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax.numpy as jnp
import numpy as np

__all__ = ["DesignSpace", "clip_to_box"]


def clip_to_box(X):
    """``X`` clipped to ``[-1, 1]`` with the one-sided derivative at the bounds.

    ``jnp.clip`` differentiates to 0.5 at exactly +-1 (a tie of ``min``/``max``),
    and GC-PFO's clipped particles sit exactly there. This clip passes the
    derivative from inside the box, 1 on ``[-1, 1]`` (bounds included) and 0
    outside, so a coordinate on a bound gets the loss's own slope there.
    """
    return jnp.where(X > 1.0, 1.0, jnp.where(X < -1.0, -1.0, X))


@dataclass(frozen=True, eq=False)
class DesignSpace:
    """A box-bounded continuous design space.

    Args:
      lower: ``(n,)`` lower bounds in physical units.
      upper: ``(n,)`` upper bounds in physical units, ``upper > lower``.
      morphology: ``(n,)`` boolean mask, True for morphology parameters; its
        complement is the control group.
      names: optional ``n`` parameter names (default ``x0 .. x{n-1}``).
    """

    lower: np.ndarray
    upper: np.ndarray
    morphology: np.ndarray
    names: tuple[str, ...] = field(default=())

    def __init__(self, lower, upper, morphology, names=None):
        lower = np.asarray(lower, dtype=np.float64).reshape(-1)
        upper = np.asarray(upper, dtype=np.float64).reshape(-1)
        morphology = np.asarray(morphology, dtype=bool).reshape(-1)
        n = lower.shape[0]
        if upper.shape != (n,) or morphology.shape != (n,):
            raise ValueError(
                f"lower, upper and morphology must all have shape ({n},); got "
                f"{lower.shape}, {upper.shape}, {morphology.shape}"
            )
        if n == 0:
            raise ValueError("a design space needs at least one parameter")
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
            raise ValueError("bounds must be finite")
        if np.any(upper <= lower):
            bad = np.flatnonzero(upper <= lower)[:5].tolist()
            raise ValueError(f"upper must exceed lower everywhere; fails at indices {bad}")
        if names is None:
            names = tuple(f"x{i}" for i in range(n))
        names = tuple(str(s) for s in names)
        if len(names) != n:
            raise ValueError(f"{len(names)} names given for {n} parameters")
        for arr in (lower, upper, morphology):
            arr.setflags(write=False)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "morphology", morphology)
        object.__setattr__(self, "names", names)

    @property
    def dim(self) -> int:
        return int(self.lower.shape[0])

    @property
    def control(self) -> np.ndarray:
        """``(n,)`` boolean mask of the control parameters."""
        return ~self.morphology

    @property
    def n_morphology(self) -> int:
        return int(self.morphology.sum())

    @property
    def n_control(self) -> int:
        return self.dim - self.n_morphology

    def to_physical(self, x):
        """Map ``(..., n)`` normalised coordinates in ``[-1, 1]`` to physical units."""
        x = jnp.asarray(x)
        lo = jnp.asarray(self.lower, dtype=x.dtype)
        hi = jnp.asarray(self.upper, dtype=x.dtype)
        return lo + (x + 1) * (0.5 * (hi - lo))

    def from_physical(self, p):
        """Map ``(..., n)`` physical values to normalised coordinates."""
        p = jnp.asarray(p)
        lo = jnp.asarray(self.lower, dtype=p.dtype)
        hi = jnp.asarray(self.upper, dtype=p.dtype)
        return 2 * (p - lo) / (hi - lo) - 1

    def check(self, x, batched: bool = False) -> np.ndarray:
        """Eagerly validate designs and return them as an array.

        Raises ``ValueError`` for a wrong shape, a non-finite entry or a value
        outside the box (beyond round-off). Use it on user input; the jitted
        losses themselves never raise (see each task's docstring).
        """
        a = np.asarray(x)
        want = "(B, %d)" % self.dim if batched else "(%d,)" % self.dim
        if (batched and (a.ndim != 2 or a.shape[1] != self.dim)) or (
            not batched and a.shape != (self.dim,)
        ):
            raise ValueError(f"design must have shape {want}; got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("design contains NaN or inf")
        if np.any(np.abs(a) > 1 + 1e-6):
            raise ValueError(
                "design lies outside the normalised box [-1, 1]; "
                f"largest |x| = {np.abs(a).max():.4g}"
            )
        return a

    def __repr__(self) -> str:
        return (
            f"DesignSpace(dim={self.dim}, morphology={self.n_morphology}, "
            f"control={self.n_control})"
        )
