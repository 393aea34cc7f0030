"""Physics engines behind one interface, in the manner of brax and jax-md.

Each engine module exposes

* ``Config``: a frozen dataclass of static settings (Python values that decide
  the compiled program: time step, damping, contact switches);
* ``Model``: the static topology (which particles, which springs);
* ``Params``: what a design (and an environment) sets, as traced arrays with
  the batch as the trailing axis;
* ``State``: the dynamic state, with a per-sample ``diverged`` flag;
* ``init(...) -> State`` and ``step(model, cfg, params, state, t) -> State``
  (``t`` is the integer step index);
* ``simulate`` and ``trajectory``, thin wrappers over the shared loops of
  :mod:`codescape.physics.scan`: ``simulate`` keeps reverse-mode memory bounded
  by chunked checkpointing, ``trajectory`` records frames for rendering.

Engines:

* :mod:`codescape.physics.mass_spring`: DiffTaichi's mass-spring robots
  (the locomotion tasks; ``docs/physics-locomotion.md``);
* :mod:`codescape.physics.pbd`: soft ladder fingers and a rigid ellipse with
  position-based contacts (the manipulation tasks; ``docs/physics-manipulation.md``),
  its static pieces in :mod:`codescape.physics.ladder` and its contact helpers in
  :mod:`codescape.physics.contact`.
"""

from . import contact, ladder, mass_spring, pbd, scan

__all__ = ["mass_spring", "pbd", "ladder", "contact", "scan"]
