"""A document written as markdown and HTML side by side, and how numbers are shown in it."""

from __future__ import annotations

import base64
import html
import os
from pathlib import Path

import numpy as np

__all__ = ["Doc", "fmt", "pct", "page", "markdown"]


def fmt(v, digits=4):
    if v is None:
        return "—"
    if isinstance(v, str):
        return v
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if not np.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
    return f"{v:.{digits}g}"


def pct(v):
    return "—" if v is None or not np.isfinite(v) else f"{100 * v:.1f}%"


class Doc:
    """Sections of markdown and HTML written side by side."""

    def __init__(self, root: Path):
        self.root = root
        self.md: list[str] = []
        self.html: list[str] = []
        self.figures: list[str] = []

    def h(self, level: int, text: str):
        self.md.append(f"{'#' * level} {text}\n\n")
        self.html.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def p(self, text: str):
        self.md.append(text + "\n\n")
        self.html.append(f"<p>{html.escape(text)}</p>")

    def table(self, header: list[str], rows: list[list]):
        if not rows:
            self.p("(no finished cells for this table)")
            return
        cells = [[fmt(c) if not isinstance(c, str) else c for c in r] for r in rows]
        self.md.append("| " + " | ".join(header) + " |\n| " + " | ".join("---" for _ in header) + " |\n"
                       + "".join("| " + " | ".join(r) + " |\n" for r in cells) + "\n")
        self.html.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"
                         + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in cells)
                         + "</table>")

    def figure(self, path: Path | None, caption: str):
        """The figure at ``path`` with its caption; nothing where there is no such figure."""
        if path is None or not Path(path).exists():
            return
        path = Path(path)
        rel = os.path.relpath(path, self.root)
        self.figures.append(rel)
        self.md.append(f"![{caption}]({rel})\n\n*{caption}*\n\n")
        mime = "image/gif" if path.suffix == ".gif" else "image/png"
        data = base64.b64encode(path.read_bytes()).decode()
        self.html.append(f'<figure><img class="fig" alt="{html.escape(caption)}" src="data:{mime};base64,{data}">'
                         f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    def pre(self, text: str):
        self.md.append("```\n" + text + "\n```\n\n")
        self.html.append(f"<pre>{html.escape(text)}</pre>")


def page(doc: Doc, title: str) -> str:
    """The HTML page of ``doc``: one self-contained file, figures embedded."""
    return ("<!doctype html><html><head><meta charset='utf-8'><title>" + html.escape(title)
            + "</title><style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
              "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;font-size:13px}"
              "img.fig{max-width:100%}figcaption{font-size:13px;color:#444}pre{background:#f4f4f4;padding:1em;"
              "overflow:auto;font-size:12px}</style></head><body>" + "\n".join(doc.html) + "</body></html>")


def markdown(doc: Doc) -> str:
    return "".join(s if s.endswith("\n") else s + "\n" for s in doc.md)
