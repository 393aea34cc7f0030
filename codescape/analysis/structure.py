"""Landscape structure from gradients (paper sections "Identifying Task-Relevant
Dimensions Using Gradients" and "Identifying Landscape Structure").

All functions take numpy or JAX arrays and return numpy arrays (analysis runs
once per region, outside any jit).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "gradient_covariance",
    "spectrum",
    "explained_variance",
    "effective_dimensionality",
    "contributions",
    "components_for",
    "reweighted",
    "gradient_tail",
    "READINGS",
]

#: how a region's gradients are read before C is formed (``reweighted``)
READINGS = ("raw", "unit", "clipped")


def gradient_covariance(grads) -> np.ndarray:
    """Uncentred gradient covariance ``C = 1/N sum_i g_i g_i^T`` (Eq. (3)).

    Args:
      grads: ``(N, n)`` gradients, one per row.
    Returns:
      ``(n, n)`` symmetric positive semi-definite matrix.
    """
    G = np.asarray(grads, dtype=np.float64)
    if G.ndim != 2 or G.shape[0] == 0:
        raise ValueError(f"grads must have shape (N, n) with N >= 1; got {G.shape}")
    return G.T @ G / G.shape[0]  # Eq. (3)


def spectrum(C) -> tuple[np.ndarray, np.ndarray]:
    """Eigendecomposition ``C = V Lambda V^T`` (Eq. (4)).

    Returns:
      ``(eigvals, eigvecs)``: eigenvalues in descending order (round-off
      negatives clipped to 0) and the matching eigenvectors as columns.
    """
    C = np.asarray(C, dtype=np.float64)
    if C.ndim != 2 or C.shape[0] != C.shape[1]:
        raise ValueError(f"C must be square; got {C.shape}")
    lam, V = np.linalg.eigh(0.5 * (C + C.T))  # Eq. (4), then ordered descending
    order = np.argsort(lam)[::-1]
    return np.clip(lam[order], 0.0, None), V[:, order]


def explained_variance(eigvals) -> np.ndarray:
    """Cumulative explained variance ``sum_{j<=i} lambda_j / sum_j lambda_j`` (all zeros -> zeros)."""
    lam = np.clip(np.asarray(eigvals, dtype=np.float64), 0.0, None)
    total = lam.sum()
    return np.cumsum(lam) / total if total > 0 else np.zeros_like(lam)


def effective_dimensionality(eigvals) -> float:
    """``ED = exp(-sum_i p_i ln p_i)``, ``p_i = lambda_i / sum_j lambda_j`` (0 ln 0 = 0).

    Returns 0.0 when every eigenvalue is zero (no gradient information).
    """
    lam = np.clip(np.asarray(eigvals, dtype=np.float64), 0.0, None)
    total = lam.sum()
    if total <= 0:
        return 0.0
    p = lam[lam > 0] / total
    return float(np.exp(-np.sum(p * np.log(p))))  # section "Effective Dimensionality ...": ED = exp(-sum p ln p)


def contributions(grads, space) -> tuple[float, float]:
    """Normalised RMS contributions of morphology and control to the gradient.

    Per gradient, the RMS magnitude of its morphology components and of its
    control components (RMS accounts for the groups' sizes); each is averaged
    over the gradients; the two averages are normalised to sum to 1 (paper
    section "Morphology and Control Contributions ...").

    Args:
      grads: ``(N, n)`` gradients.
      space: a DesignSpace (or a boolean morphology mask of shape ``(n,)``).
    Returns:
      ``(morphology, control)``, summing to 1 (``(nan, nan)`` if all gradients vanish).
    """
    G = np.asarray(grads, dtype=np.float64)
    morph = np.asarray(getattr(space, "morphology", space), dtype=bool)
    if G.ndim != 2 or G.shape[1] != morph.shape[0]:
        raise ValueError(f"grads must have shape (N, {morph.shape[0]}); got {G.shape}")
    if morph.all() or not morph.any():
        raise ValueError("contributions need both morphology and control parameters")
    rms_m = np.sqrt(np.mean(G[:, morph] ** 2, axis=1)).mean()
    rms_c = np.sqrt(np.mean(G[:, ~morph] ** 2, axis=1)).mean()
    total = rms_m + rms_c
    if total <= 0:
        return float("nan"), float("nan")
    return float(rms_m / total), float(rms_c / total)


def components_for(eigvals, fraction: float = 0.9) -> int:
    """Eigenvectors needed to explain ``fraction`` of the gradient variance (0 if C = 0)."""
    ev = explained_variance(eigvals)
    if ev[-1] <= 0:
        return 0
    return int(np.searchsorted(ev, fraction - 1e-12) + 1)


def reweighted(grads, reading: str = "raw") -> np.ndarray:
    """The gradients as one reading of the region sees them.

    ``"raw"``: as evaluated (the paper). ``"unit"``: each divided by its norm
    (zero gradients stay zero), so every sample weighs the same in C.
    ``"clipped"``: norms above the region's median norm scaled down to it, so
    the tail cannot dominate C while typical gradients keep their size.
    """
    G = np.asarray(grads, dtype=np.float64)
    if reading not in READINGS:
        raise ValueError(f"reading must be one of {READINGS}, got {reading!r}")
    if reading == "raw":
        return G
    norm = np.linalg.norm(G, axis=1, keepdims=True)
    safe = np.where(norm > 0, norm, 1.0)
    if reading == "unit":
        return G / safe
    cap = np.median(norm[norm > 0]) if np.any(norm > 0) else 0.0
    return G * np.minimum(1.0, cap / safe)


def gradient_tail(grads) -> tuple[float, float]:
    """``(max / median gradient norm, share of tr C carried by the largest gradient)``."""
    G = np.asarray(grads, dtype=np.float64)
    sq = np.sum(G * G, axis=1)
    if G.shape[0] == 0 or sq.sum() <= 0:
        return float("nan"), float("nan")
    norm = np.sqrt(sq)
    med = np.median(norm)
    return (float(norm.max() / med) if med > 0 else float("inf")), float(sq.max() / sq.sum())
