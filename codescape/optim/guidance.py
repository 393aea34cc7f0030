"""GC-PFO's options beyond the paper (codescape's own, fields of :class:`~codescape.optim.pfo.GCPFO`)
and the functions they rest on: how far a region trusts its gradients, a covariance it learns from
selection, momentum per particle.

Each compiles into the program only when set (on/off is a static choice, the value is read from
the state), so that with every default the program is the literal algorithm's, bit for bit:

* ``step``: ``"literal"`` (default: ``beta = V Lambda~``, step covariance
  ``sigma^2 V Lambda~^2 V^T``) or ``"sqrt"`` (``beta = V Lambda~^(1/2)``, step
  covariance ``sigma^2 C / mean(lambda)``: on average as long as PFO's step).
* ``grad_norm="clip"``: each gradient's norm capped at the median norm of the
  region's non-zero gradients before C is formed (the landscape's "clipped"
  reading): a heavy tail keeps its direction but not its weight.
* ``shrinkage`` ``a`` in [0, 1] (default 0): the step is
  ``sqrt(1 - a) beta eta + sqrt(a) eta'``, covariance ``(1 - a) beta beta^T + a I``
  (with ``step="sqrt"``: ``(1 - a) C / mean(lambda) + a I``).
* ``grad_step`` ``g`` (default 0): each particle also moves along its own
  negative unit gradient by ``g x agreement x sigma sqrt(n)`` (``sigma sqrt(n)``:
  the expected length of PFO's step), ``agreement`` in [0, 1] the length of the
  mean of the region's unit gradients: near 1 where they agree, near
  ``1 / sqrt(P)`` where they point anywhere (a chaotic region). A particle
  without a finite gradient gets no drift.
* ``trust`` (default None: off): a particle's move is at most this long, in
  box units (longer moves are scaled down, their direction kept).
* ``dead``: ``"keep"`` (default) or ``"reseed"``: a dead region (GC-PFO: every
  gradient missing or zero; PFO: no finite loss) restarts from the ``P`` best
  particles of the whole population with PFO's isotropic step; diagnostic
  ``reseeded`` (only then recorded).
* ``chaos_trust`` ``c`` (default 0: off): a region's gradients weigh ``w = agreement^c / tail``
  (:func:`~codescape.optim.guidance.trust_weight`): the step is ``sqrt(w)`` of its gradient
  step and ``sqrt(1 - w)`` isotropic, and the ``grad_step`` and ``momentum`` moves are ``w`` of
  theirs; diagnostic ``trust``.
* ``selection_cov`` ``r`` in (0, 1] (default 0: off): each region keeps a diagonal covariance
  learned from its survivors at rate ``r`` (:func:`~codescape.optim.guidance.selection_covariance`,
  Sep-CMA-ES's rank-mu update) that shapes every isotropic step (PFO's, the ``shrinkage`` share,
  the fallbacks): with ``shrinkage`` ``a``, ``a D + (1 - a) beta beta^T``, Guided ES's mixture.
* ``momentum`` ``m`` (default 0: off): each particle carries Adam moments of its own gradient
  through the resampling and moves ``m`` box units per coordinate at most along them
  (:func:`~codescape.optim.guidance.adam_moments`), so on a smooth landscape the filter descends
  as Adam does.

The functions are pure, of one ``tell``'s arrays, ``(R, P, n)`` for ``R`` regions of ``P``
particles in ``n`` dimensions; ``idx`` ``(R, P)`` is the resampling's choice of survivors.

Each option is a :class:`Term` of GC-PFO's ``tell``, in the spirit of ``optax.chain``: the tell is a
fixed pipeline of stages (:data:`STAGES`), and at each stage every term that is on, in the order of
:data:`TERMS`, reads the tell's values and returns those it changes. Which terms are on is fixed
when the algorithm is built (:meth:`~codescape.optim.pfo.GCPFO.terms`), so each combination is
its own program and the literal algorithm's program holds none of them.
"""

from __future__ import annotations

from types import SimpleNamespace

import jax.numpy as jnp

from .covariance import clip_factor

__all__ = ["unit", "agreement", "drift", "trust_weight", "selection_covariance", "adam_moments", "ADAM_BETAS",
           "Tell", "Term", "STAGES", "TERMS", "run_stage"]

#: the per-particle Adam's decay rates (``momentum``), optax's defaults
ADAM_BETAS = (0.9, 0.999)


def unit(G):
    """Each gradient divided by its norm (zero gradients stay zero)."""
    norm = jnp.linalg.norm(G, axis=2, keepdims=True)
    return G / jnp.where(norm > 0, norm, 1.0)


def agreement(G):
    """``(R,)``: the length of the mean of each region's unit gradients, in [0, 1]: near 1 where
    they agree, near ``1 / sqrt(P)`` where they point anywhere (a chaotic region), 0 without any."""
    return jnp.linalg.norm(jnp.mean(unit(G), axis=1), axis=1)


def drift(G, idx, hp, n):
    """``grad_step``: the move of each resampled particle along its own negative unit gradient,
    ``grad_step x agreement x sigma sqrt(n)`` long."""
    length = hp["grad_step"] * agreement(G) * hp["sigma"] * jnp.sqrt(jnp.asarray(n, G.dtype))
    return -length[:, None, None] * jnp.take_along_axis(unit(G), idx[..., None], axis=1)


def trust_weight(G, hp):
    """``chaos_trust``: ``(R,)`` the weight of a region's gradients, ``agreement ** chaos_trust`` times
    ``1 / tail`` with ``tail`` the ratio of its largest to its median non-zero gradient norm: it
    falls where the gradients disagree or one dominates (the signs of a chaotic rollout), rises to 1
    where they agree. Costs one pass over the region's gradients (no rollout)."""
    norm = jnp.linalg.norm(G, axis=2)  # (R, P)
    nz = norm > 0
    med = jnp.nanmedian(jnp.where(nz, norm, jnp.nan), axis=1)
    tail = jnp.where(jnp.any(nz, axis=1), jnp.max(norm, axis=1) / jnp.where(med > 0, med, 1.0), jnp.inf)
    return agreement(G) ** hp["chaos_trust"] / jnp.maximum(tail, 1.0)


def selection_covariance(D, X, x_res, sigma, rate):
    """``selection_cov``: each region's diagonal covariance ``D`` ``(R, n)`` (mean 1) after one
    selection: ``(1 - rate) D + rate y^2``, ``y`` the survivors' offsets from the region's evaluated
    mean in units of ``sigma``, averaged over the survivors, then scaled back to mean 1 (``sigma``
    keeps the step's length; ``D`` its shape, as Sep-CMA-ES's rank-mu update does)."""
    y = (x_res - jnp.mean(X, axis=1, keepdims=True)) / sigma
    D = (1 - rate) * D + rate * jnp.mean(y ** 2, axis=1)
    return D / jnp.maximum(jnp.mean(D, axis=1, keepdims=True), 1e-12)


def adam_moments(m, v, count, g, idx):
    """``momentum``: each particle's Adam moments carried to its survivor (resampled with it) and
    updated with the survivor's own gradient ``g`` ``(R, P, n)``; returns ``(m, v, count, move)``,
    ``move`` the bias-corrected ``m / (sqrt(v) + 1e-8)`` (its direction, per coordinate at most 1).
    Written out rather than ``optax.scale_by_adam`` vmapped per particle: that rounds differently in
    the last bit (2.4e-7 of a move after two steps, measured), and the committed runs were made with this."""
    b1, b2 = ADAM_BETAS
    m = jnp.take_along_axis(m, idx[..., None], axis=1)
    v = jnp.take_along_axis(v, idx[..., None], axis=1)
    count = jnp.take_along_axis(count, idx, axis=1) + 1
    m = b1 * m + (1 - b1) * g
    v = b2 * v + (1 - b2) * g ** 2
    t = count[..., None].astype(g.dtype)
    move = (m / (1 - b1 ** t)) / (jnp.sqrt(v / (1 - b2 ** t)) + 1e-8)
    return m, v, count, move


# ------------------------------------------------------------------ the terms of GC-PFO's tell
class Tell(SimpleNamespace):
    """The values of one ``tell`` as they pass its stages: ``X``, ``L``, ``idx``, ``x_res`` (the
    resampling), ``hp``, ``extra`` (what the terms carry in the state), ``G`` (the region's gradients,
    as the stage has them), ``norm`` (their norms before the unit reading), ``step`` and ``iso``
    (the direction step and an isotropic one, in units of ``sigma``), ``dead`` ``(R,)``, ``w`` (the
    gradients' trust, ``chaos_trust``), ``drift`` (``grad_step``), ``adam`` (``momentum``)."""


#: the stages of GC-PFO's tell at which a term may act, in the order they run
STAGES = ("learn",   # after the resampling: what is learned from the selection
          "raw",     # the gradients as evaluated (a missing one zero)
          "scaled",  # each region's gradients divided by the power of two at its largest entry
          "normed",  # after the unit reading (``norm``: the norms before it)
          "mix",     # the step drawn along the directions, beside an isotropic one
          "move")    # the step to take (after the ablations' mask), before it is taken


class Term:
    """One of GC-PFO's options beyond the paper: on when its field is set, acting at the stages
    (:data:`STAGES`) it defines; each returns the values of the :class:`Tell` it changes."""

    field = ""
    #: the field's value that turns the term on (None: any value but 0, None or "")
    value = None

    @classmethod
    def on(cls, algo) -> bool:
        v = getattr(algo, cls.field)
        return bool(v) if cls.value is None else v == cls.value

    def carry(self, x):
        """What the term keeps in the state's ``extra`` from one tell to the next (``x``: the particles)."""
        return {}


def _trust(t):
    return 1.0 if t.w is None else t.w[:, None, None]


class SelectionCov(Term):
    field = "selection_cov"

    def carry(self, x):
        return {"cov": jnp.ones((x.shape[0], x.shape[2]), x.dtype)}

    def learn(self, t):
        return {"extra": {**t.extra, "cov": selection_covariance(t.extra["cov"], t.X, t.x_res, t.hp["sigma"],
                                                                  t.hp["selection_cov"])}}


class Momentum(Term):
    field = "momentum"

    def carry(self, x):
        return {"m": jnp.zeros_like(x), "v": jnp.zeros_like(x), "count": jnp.zeros(x.shape[:2], jnp.int32)}

    def raw(self, t):  # each survivor's own gradient, unscaled
        e = t.extra
        m, v, count, adam = adam_moments(e["m"], e["v"], e["count"], jnp.take_along_axis(t.G, t.idx[..., None], axis=1),
                                         t.idx)
        return {"extra": {**e, "m": m, "v": v, "count": count}, "adam": adam}

    def move(self, t):
        return {"step": t.step - jnp.where(t.dead[:, None, None], 0.0, _trust(t) * t.hp["momentum"] * t.adam)
                / t.hp["sigma"]}


class ChaosTrust(Term):
    field = "chaos_trust"

    def scaled(self, t):
        return {"w": trust_weight(t.G, t.hp)}

    def mix(self, t):  # the gradients' share of the step: as far as the region trusts them
        w = t.w[:, None, None]
        return {"step": jnp.sqrt(w) * t.step + jnp.sqrt(1 - w) * t.iso}


class Clip(Term):
    field, value = "grad_norm", "clip"

    def normed(self, t):
        return {"G": t.G * clip_factor(t.norm)}


class GradStep(Term):
    field = "grad_step"

    def normed(self, t):
        return {"drift": drift(t.G, t.idx, t.hp, t.G.shape[2])}

    def move(self, t):
        return {"step": t.step + jnp.where(t.dead[:, None, None], 0.0, _trust(t) * t.drift) / t.hp["sigma"]}


class Shrinkage(Term):
    field = "shrinkage"

    def mix(self, t):
        a = t.hp["shrinkage"]
        return {"step": jnp.sqrt(1 - a) * t.step + jnp.sqrt(a) * t.iso}


class Reseed(Term):
    """``dead="reseed"``: a dead region restarts from the ``P`` best particles, with isotropic steps."""
    field, value = "dead", "reseed"

    def move(self, t):
        R, P, n = t.X.shape
        best = t.X.reshape(R * P, n)[jnp.argsort(t.L.reshape(R * P), stable=True)[:P]]
        dead = t.dead[:, None, None]
        return {"x_res": jnp.where(dead, best[None], t.x_res), "step": jnp.where(dead, t.iso, t.step)}


class Trust(Term):
    """``trust``: a move at most ``trust`` long, ``step * sigma`` scaled down to it."""
    field = "trust"  # None: off (validate asks for trust > 0 otherwise)

    def move(self, t):
        size = t.hp["sigma"] * jnp.linalg.norm(t.step, axis=2, keepdims=True)
        return {"step": jnp.where(size > t.hp["trust"], t.step * (t.hp["trust"] / jnp.where(size > 0, size, 1.0)),
                                  t.step)}


#: every term, in the order they act at each stage
TERMS = (SelectionCov, Clip, Shrinkage, ChaosTrust, Reseed, GradStep, Momentum, Trust)


def run_stage(terms, stage: str, t: Tell) -> Tell:
    """``t`` after every term of ``terms`` that acts at ``stage`` has acted, in order."""
    for term in terms:
        act = getattr(term, stage, None)
        if act is not None:
            t = Tell(**{**vars(t), **act(t)})
    return t
