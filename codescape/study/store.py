"""A results store: a study's finished cells in a compact form, kept in a folder that git
can hold (``docs/results/<scale>/``), so that a long study spans sessions and machines.

A study run with ``results=DIR`` first *imports* every cell the store holds into its
study directory (so those cells count as finished and are not recomputed), then
*exports* each cell as it finishes, and the report at the end; with ``commit=True``
each export is also a git commit of the store. The compact form of a cell is what the
report is built from, without checkpoints (:func:`compact_files`):

* every cell: ``cell.json``, the run's ``config.json`` and ``best.npz``;
* GC-PFO-family (variants included) and PFO runs: ``history.csv`` (the report's diagnostics figure);
* runs of the study's first seed: ``explored.npz`` (the t-SNE uses that seed); once the
  benchmark grid has finished, :func:`prune_explored` drops those of the settings that
  were not selected, which the t-SNE does not read;
* landscape cells: ``regions.csv``, ``means.npz`` and the regions' spectra, the files of
  ``regions/`` packed into one ``regions.npz`` (:func:`pack_regions`; importing unpacks it);
* renderings: the GIF and the still.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np

from .. import io as cio
from ..optim.registry import registered
from ..optim.pfo import GCPFO

__all__ = ["compact_files", "import_cells", "checkout", "export_cell", "export_report", "prune_explored",
           "pack_regions", "unpack_regions", "commit"]



def _gc_family(algo) -> bool:
    """GC-PFO and its subclasses (ablations, variants, PFO): their history.csv is kept, the diagnostics."""
    cls = registered(str(algo))
    return cls is not None and issubclass(cls, GCPFO)


_PACKED = "regions.npz"  # a landscape cell's regions/ in the store


def compact_files(cell_dir: Path, spec: dict, first_seed: int) -> list[Path]:
    """The files of a finished cell that the store keeps as they are (module docstring;
    a landscape's ``regions/`` is packed, not listed)."""
    keep = []
    for f in sorted(p for p in cell_dir.rglob("*") if p.is_file()):
        rel = f.relative_to(cell_dir)
        name = rel.parts[0]
        if name in ("cell.json", "config.json", "best.npz", "best.gif", "best.png"):
            keep.append(f)
        elif spec["kind"] == "landscape" and name in ("regions.csv", "means.npz"):
            keep.append(f)
        elif name == "history.csv" and _gc_family(spec.get("algo")):
            keep.append(f)
        elif name == "explored.npz" and int(spec.get("seed", 0)) == int(first_seed):
            keep.append(f)
    return keep


def pack_regions(regions: Path) -> dict[str, np.ndarray]:
    """The per-region files ``r*.npz`` of a landscape's ``regions/`` as one set of arrays:
    each field stacked over the regions, in file order, and ``region_file`` their names."""
    files = sorted(Path(regions).glob("r*.npz"))
    zs = [cio.load_npz(f) for f in files]
    packed = {k: np.stack([z[k] for z in zs]) for k in (zs[0] if zs else {})}
    return {"region_file": np.asarray([f.stem for f in files], dtype=str), **packed}


def unpack_regions(packed: dict[str, np.ndarray], regions: Path) -> None:
    """Write the per-region files of :func:`pack_regions`'s arrays into ``regions/``."""
    for i, stem in enumerate(packed["region_file"]):
        cio.save_npz(Path(regions) / f"{stem}.npz", **{k: v[i] for k, v in packed.items() if k != "region_file"})


def import_cells(store: Path, root: Path) -> int:
    """Copy every cell the store holds into the study directory ``root`` where ``root``
    does not hold it finished yet; returns how many were copied. ``cell.json`` goes last,
    so an interrupted import leaves an unfinished cell, which reruns."""
    n = 0
    for mark in sorted((Path(store) / "cells").rglob("cell.json")):
        src = mark.parent
        dst = Path(root) / src.relative_to(store)
        if (dst / "cell.json").exists():
            continue
        for f in sorted(p for p in src.rglob("*") if p.is_file() and p.name != "cell.json"):
            if f.name == _PACKED and f.parent == src:
                unpack_regions(cio.load_npz(f), dst / "regions")
            else:
                cio.atomic_write(dst / f.relative_to(src), f.read_bytes())
        cio.atomic_write(dst / "cell.json", mark.read_bytes())
        n += 1
    return n


def checkout(store: Path, root: Path) -> Path:
    """A study directory ``root`` holding the store's cells (:func:`import_cells`), ``study.json``
    and ``failed.json``: what :func:`codescape.study.load_results` reads and the report is made from."""
    import_cells(store, root)
    for name in ("study.json", "failed.json"):
        if (Path(store) / name).exists():
            cio.atomic_write(Path(root) / name, (Path(store) / name).read_bytes())
    return Path(root)


def export_cell(root: Path, store: Path, cell_id: str, first_seed: int) -> Path:
    """Write the compact form of the finished cell ``cell_id`` into the store (``cell.json`` last)."""
    src = Path(root) / "cells" / cell_id
    dst = Path(store) / "cells" / cell_id
    spec = cio.load_json(src / "cell.json")["spec"]
    files = compact_files(src, spec, first_seed)
    for f in files:
        if f.name != "cell.json" or f.parent != src:
            cio.atomic_write(dst / f.relative_to(src), f.read_bytes())
    if spec["kind"] == "landscape" and (src / "regions").is_dir():
        cio.save_npz(dst / _PACKED, **pack_regions(src / "regions"))
    cio.atomic_write(dst / "cell.json", (src / "cell.json").read_bytes())
    return dst


def prune_explored(store: Path, keep_ids) -> int:
    """Remove from the store the ``explored.npz`` of every cell not in ``keep_ids`` (the
    runs the t-SNE reads, :func:`~codescape.study.plan.exploration_cells`); returns how
    many were removed. The study directory keeps its own."""
    keep = {str(Path(i)) for i in keep_ids}
    n = 0
    for f in sorted((Path(store) / "cells").rglob("explored.npz")):
        if str(f.parent.relative_to(Path(store) / "cells")) not in keep:
            f.unlink()
            n += 1
    return n


def export_report(root: Path, store: Path, report: bool = True) -> None:
    """``study.json`` and ``failed.json`` into the store, and with ``report`` the report
    (``report.md``, ``report.html``, ``summary.json`` and ``figures/``); a run that wrote no
    report leaves the store's as it was rather than copying an older one from ``root``."""
    names = ("study.json", "failed.json") + (("report.md", "report.html", "summary.json") if report else ())
    for name in names:
        if (Path(root) / name).exists():
            cio.atomic_write(Path(store) / name, (Path(root) / name).read_bytes())
    figs = Path(root) / "figures"
    if report and figs.exists():
        shutil.copytree(figs, Path(store) / "figures", dirs_exist_ok=True)


def commit(store: Path, message: str) -> bool:
    """``git add`` the store and commit it alone (other staged changes are left as they
    are); False when there was nothing to commit or the store is not in a git checkout."""
    store = Path(store).resolve()
    try:
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=store, capture_output=True, text=True,
                             timeout=30, check=True).stdout.strip()
        subprocess.run(["git", "add", "--", str(store)], cwd=top, capture_output=True, timeout=120, check=True)
        r = subprocess.run(["git", "commit", "-q", "-m", message, "--", str(store)], cwd=top, capture_output=True,
                           text=True, timeout=120)
        return r.returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False
