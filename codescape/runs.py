"""Run directories: the one place that decides what a run writes and how it resumes.

Every producer (``optimize``, ``analysis.sample_regions``, the study) writes
through a :class:`RunDir`:

* ``config.json``: the run's *record* (task, configuration, seed, versions);
* ``<name>.npz`` + ``<name>.json``: a checkpoint, the state pytree's leaves
  stored by key path (``.x``, ``.hp['sigma']``, ...) beside JSON metadata;
* ``history.csv`` (or any table): one row per iteration;
* ``best.npz``: the best design and its loss.

Every file is written atomically (:func:`codescape.io.atomic_write`), so a kill
leaves either the old or the new file. :meth:`RunDir.check_record` is the one
resume check: a run may continue a directory only if its record equals the
stored one in everything but the versions.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from . import io as cio

__all__ = ["RunDir", "record_differences", "normalise"]

#: record keys that may differ between a run and its resumption (``time_step`` is read off the
#: task's configuration, which is compared; older code did not write it)
IGNORED = ("versions", "time_step")


def normalise(obj):
    """``obj`` as JSON would store it (tuples become lists, numpy scalars numbers)."""
    return json.loads(json.dumps(obj, default=cio.jsonable))


def record_differences(old: dict, new: dict, ignore=IGNORED) -> list[str]:
    """``key: old -> new`` for every setting that differs (``ignore`` skipped at the top),
    nested settings by their dotted path (``hyperparameters.sigma: 0.2 -> 0.3``), so that
    only what differs is named."""
    out: list[str] = []

    def walk(a, b, prefix):
        keys = [k for k in dict.fromkeys([*a, *b]) if not (prefix == "" and k in ignore)]
        for k in keys:
            va, vb = a.get(k, "<absent>"), b.get(k, "<absent>")
            if va == vb:
                continue
            if isinstance(va, dict) and isinstance(vb, dict):
                walk(va, vb, f"{prefix}{k}.")
            else:
                out.append(f"{prefix}{k}: {va!r} -> {vb!r}")

    walk(normalise(old), normalise(new), "")
    return out


def _restore(template, value):
    """A stored leaf in the template's type (arrays keep dtype; Python scalars stay scalars)."""
    if isinstance(template, (bool, int, float)):
        return type(template)(value)
    return jnp.asarray(value, dtype=template.dtype)


class RunDir:
    """A run's directory (created on first write).

    Args:
      path: the directory.
    """

    RECORD = "config.json"

    def __init__(self, path):
        self.path = Path(path)

    def __truediv__(self, name) -> Path:
        return self.path / name

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    # ------------------------------------------------------------ the record
    def read_record(self) -> dict | None:
        f = self.path / self.RECORD
        return cio.load_json(f) if f.exists() else None

    def check_record(self, record: dict) -> bool:
        """Raise unless a stored record equals ``record`` but for the versions.

        Returns:
          True if the directory held a record (so there is something to resume).
        Raises:
          ValueError: naming every key that differs, with both values.
        """
        old = self.read_record()
        if old is None:
            return False
        diff = record_differences(old, record)
        if diff:
            raise ValueError(f"{self.path} holds a run with another configuration; differing: " + "; ".join(diff))
        return True

    def write_record(self, record: dict) -> Path:
        return cio.save_json(self.path / self.RECORD, record)

    # -------------------------------------------------------- checkpoints
    def has_checkpoint(self, name: str = "checkpoint") -> bool:
        return (self.path / f"{name}.npz").exists()

    def save_checkpoint(self, tree, meta: dict, name: str = "checkpoint", **arrays) -> None:
        """Store ``tree``'s leaves by key path, extra ``arrays`` and ``meta`` in one file.

        ``meta`` travels inside the ``.npz`` as JSON, so the one atomic write
        replaces the arrays and the metadata together: a kill leaves the previous
        checkpoint whole. A separate ``{name}.json`` of older code is removed.
        """
        leaves = {f"tree{jax.tree_util.keystr(p)}": np.asarray(v) for p, v in jax.tree_util.tree_flatten_with_path(tree)[0]}
        text = json.dumps(meta, default=cio.jsonable)
        cio.save_npz(self.path / f"{name}.npz", _meta=np.asarray(text), **leaves, **arrays)
        (self.path / f"{name}.json").unlink(missing_ok=True)

    def checkpoint_meta(self, name: str = "checkpoint") -> dict | None:
        """The metadata of the stored checkpoint, or None where there is none."""
        if not self.has_checkpoint(name):
            return None
        return self._read_checkpoint(name)[1]

    def _read_checkpoint(self, name: str) -> tuple[dict, dict]:
        try:
            z = cio.load_npz(self.path / f"{name}.npz")
            if "_meta" in z:
                return z, json.loads(str(z.pop("_meta")))
            meta = cio.load_json(self.path / f"{name}.json")  # older code: two files, matched by a stamp
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:  # not what save_checkpoint wrote
            raise ValueError(
                f"{self.path}/{name}.npz is not a valid checkpoint file ({type(e).__name__}); it cannot be "
                f"resumed: delete {name}.npz and {name}.json there to start the run again, or choose another --out"
            ) from None
        if int(z.pop("_stamp")) != int(meta.get("stamp", 0)):
            raise ValueError(
                f"{self.path}/{name}: arrays and metadata are from different saves (a checkpoint of older "
                f"code, torn by a kill between its two files); delete {name}.npz and {name}.json there to "
                f"start the run again")
        return z, meta

    def load_checkpoint(self, template, name: str = "checkpoint", derive=None) -> tuple[Any, dict, dict]:
        """``(tree, meta, arrays)`` of a checkpoint; ``tree`` takes ``template``'s structure.

        Args:
          derive: optional ``meta -> tree`` (``template``'s structure): the state the
            run's configuration gives at the checkpoint's restart. A hyperparameter
            leaf (``.hp[...]``) that the checkpoint lacks, because older code kept it
            in the compiled program (GC-PFO's ``iterations`` and readings), is taken
            from it; those leaves are functions of the configuration only. So is a
            diagnostic leaf (``.diag[...]``) that older code did not record: the
            last ``tell``'s diagnostics are already in the history, and the next
            ``tell`` replaces them.

        Raises:
          ValueError: if the file is not a checkpoint, an older two-file checkpoint's
            arrays and metadata are from different saves, or a leaf of the template
            is missing (and cannot be derived).
        """
        z, meta = self._read_checkpoint(name)
        flat, treedef = jax.tree_util.tree_flatten_with_path(template)
        keys = [f"tree{jax.tree_util.keystr(p)}" for p, _ in flat]
        missing = [k for k in keys if k not in z]
        if missing and derive is not None and all(k.startswith(("tree.hp[", "tree.diag[")) for k in missing):
            derived = jax.tree_util.tree_leaves(derive(meta))
            z.update({k: np.asarray(derived[i]) for i, k in enumerate(keys) if k in missing})
        elif missing:
            raise ValueError(f"{self.path}/{name}: checkpoint lacks state leaves {missing}")
        tree = jax.tree_util.tree_unflatten(treedef, [_restore(v, z.pop(k)) for k, (_, v) in zip(keys, flat)])
        arrays = {k: v for k, v in z.items() if not k.startswith("tree")}
        return tree, meta, arrays

    # ------------------------------------------------------ tables, bests
    def write_table(self, rows: list[dict], columns: list[str], name: str = "history.csv") -> Path:
        return cio.write_table(self.path / name, rows, columns)

    def read_table(self, name: str = "history.csv") -> list[dict]:
        return cio.read_table(self.path / name)

    def save_best(self, x, loss, **extra) -> Path:
        """``best.npz``: ``x`` (the design in the normalised box), ``loss`` and ``extra`` arrays."""
        return cio.save_npz(self.path / "best.npz", x=x, loss=loss, **extra)
