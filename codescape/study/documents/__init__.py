"""The study's documents, rendered from its summary: ``report.md``, ``report.html`` (one
self-contained page) and the figures (which also read the arrays the results point to).

Each section is a small function of the summary (:mod:`.overview`, :mod:`.benchmark`,
:mod:`.parts`, :mod:`.landscape`); :func:`render` puts them in order: the headline and its
caveats first, provenance last. :func:`write_report` writes the summary, the figures and the
two documents; :func:`report` does all of it for a study directory.
"""

from __future__ import annotations

from pathlib import Path

from ... import io as cio
from ..results import Results, load
from ..scales import PARTS, from_record, sections
from ..summary import References, committed, summarise
from . import benchmark as bm
from . import convergence as cg
from . import held_out as ho
from . import landscape as ls
from . import overview as ov
from . import parts as pt
from .doc import Doc, markdown, page
from .figures import draw

__all__ = ["render", "write_report", "report", "SECTIONS"]


#: each part's column in the report: its sections, each ``(doc, summary, scale, figures)``, written
#: once however many parts share it, in the order of :data:`~..scales.PARTS` (the stability part's
#: numbers stand in the other sections and in the reproducibility section)
SECTIONS = {
    "benchmark": (bm.benchmark,),
    "efficiency": (bm.benchmark, pt.efficiency),
    "exploration": (pt.exploration,),
    "ablation": (pt.ablation,),
    "landscape": (ls.landscape,),
    "readings": (ls.readings,),
    "designs": (bm.benchmark, pt.designs),
    "stability": (),
    "held-out": (ho.held_out,),
    "convergence": (cg.convergence,),
}
assert tuple(SECTIONS) == PARTS, "every part of scales.PARTS has its report sections, in its order"


def render(s: dict, figs: dict | None = None, root: Path | None = None) -> Doc:
    """The report of summary ``s`` (``figs``: figure name -> path; none: the report without figures)."""
    figs, sc, parts = figs or {}, from_record(s["configuration"]["scale"]), set(s["parts"])
    doc = Doc(Path(root or "."))
    doc.h(1, f"Scale: {sc.name} — codescape study report")
    ov.scope(doc, s, sc)
    ov.progress(doc, s)
    bm.headline(doc, s, sc)
    ov.overview(doc, s, sc)
    for section in sections(SECTIONS, parts):
        section(doc, s, sc, figs)
    pt.reproducibility(doc, s, sc, figs)
    ov.compute(doc, s)
    ov.failed(doc, s)
    ov.provenance(doc, s)
    return doc


def write_report(results: Results, summary: dict | None = None, out=None, references: References | None = None) -> Path:
    """Write ``summary.json``, the figures, ``report.md`` and ``report.html`` of ``results`` into
    ``out`` (default the study directory); returns the path of ``report.html``. Without a
    ``summary``, it is computed from ``results`` and ``references`` (default: the committed results
    of this checkout that its scale compares with, :func:`~codescape.study.summary.committed`)."""
    out = Path(out or results.root)
    refs = references if references is not None else committed(results.scale.name)
    s = summary if summary is not None else summarise(results, refs)
    figs = draw(s, results, out / "figures")
    cio.save_json(out / "summary.json", s)
    doc = render(s, figs, out)
    cio.atomic_write(out / "report.md", markdown(doc).encode())
    return cio.atomic_write(out / "report.html", page(doc, f"codescape study: {s['scale']}").encode())


def report(root) -> Path:
    """The report of the study directory ``root`` (:func:`write_report` of its results)."""
    return write_report(load(root))
