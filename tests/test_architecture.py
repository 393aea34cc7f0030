"""The shape of the house (docs/architecture.md): small files, layers without cycles,
no reaching into another package's private names."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent / "codescape"
FILES = sorted(ROOT.rglob("*.py"))


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path):
    """``(module, names)`` of every import in the file, resolved to absolute names,
    with whether it runs at import time (top level) or lazily (inside a function)."""
    tree = ast.parse(path.read_text())
    mod = _module(path)
    pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    lazy = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
            for n in ast.walk(f)}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            yield base, [a.name for a in node.names], id(node) in lazy
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, [], id(node) in lazy


def test_no_file_over_400_lines():
    long = {str(f.relative_to(ROOT)): n for f in FILES if (n := len(f.read_text().splitlines())) > 400}
    assert not long, long


def _code_lines(fn) -> int:
    """A function's lines from its ``def`` to its end, its docstring left out (a docstring
    documents the function; it adds no logic)."""
    n = fn.end_lineno - fn.lineno + 1
    first = fn.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        n -= first.end_lineno - first.lineno + 1
    return n


def test_no_function_over_60_lines():
    long = [f"{f.relative_to(ROOT)}: {n.name} ({_code_lines(n)} lines)" for f in FILES
            for n in ast.walk(ast.parse(f.read_text()))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and _code_lines(n) > 60]
    assert not long, long


def test_no_import_cycle():
    """No circle between modules, counting the imports inside functions too (layers import only downwards)."""
    mods = {_module(f): f for f in FILES}
    graph = {}
    for m, f in mods.items():
        deps = set()
        for base, names, lazy in _imports(f):
            if not base.startswith("codescape"):
                continue
            for n in names or [""]:
                cand = f"{base}.{n}" if n else base
                deps.add(cand if cand in mods else base)
        graph[m] = {d for d in deps if d in mods and d != m}

    graph.pop("codescape")  # the top package only re-exports

    def cycle_from(start):
        stack = [(start, [start])]
        seen = set()
        while stack:
            node, path = stack.pop()
            for d in graph.get(node, ()):
                if d == start:
                    return path + [d]
                if d not in seen:
                    seen.add(d)
                    stack.append((d, path + [d]))
        return None

    cycles = [c for m in graph if (c := cycle_from(m))]
    assert not cycles, cycles[:3]


def test_the_layers_import_only_downwards_as_the_architecture_doc_draws_them():
    """The first diagram of docs/architecture.md names the layers in order; no module of a layer
    imports one of a layer drawn after it (imports inside functions counted too)."""
    doc = (ROOT.parent / "docs" / "architecture.md").read_text()
    layers = [w.strip() for w in doc.split("```")[1].strip().splitlines()[0].split("->")]
    assert layers == ["physics", "tasks", "runs", "optim", "analysis", "study", "cli"], layers

    def layer(mod: str):
        part = mod.split(".")[1] if mod.count(".") else None
        return layers.index(part) if part in layers else None

    up = [f"{_module(f)} -> {base}" for f in FILES for base, _, _ in _imports(f)
          if base.startswith("codescape.") and layer(_module(f)) is not None and layer(base) is not None
          and layer(base) > layer(_module(f))]
    assert not up, up


def test_the_study_runner_does_not_import_the_report():
    """The run side (plan, cells, runner, store, executors) never imports the summary or the documents."""
    run_side = ["plan", "tuning", "cells", "packing", "runner", "store", "ray_executor", "scales"]
    for name in run_side:
        for base, names, _ in _imports(ROOT / "study" / f"{name}.py"):
            targets = [base] + [f"{base}.{n}" for n in names]
            assert not any(t.startswith(("codescape.study.summary", "codescape.study.documents")) for t in targets), name


def test_nothing_reaches_a_private_name_of_another_package():
    bad = []
    for f in FILES:
        mod = _module(f)
        pkg = mod if f.name == "__init__.py" else mod.rsplit(".", 1)[0]
        for base, names, _ in _imports(f):
            if not base.startswith("codescape"):
                continue
            target = base.rsplit(".", 1)[0] if base.split(".")[-1].startswith("_") else base
            for n in names:
                private = n.startswith("_") or base.split(".")[-1].startswith("_")
                if private and not (target == pkg or target.startswith(pkg + ".")):
                    bad.append(f"{mod}: from {base} import {n}")
    assert not bad, bad


@pytest.mark.parametrize("doc", ["architecture.md", "physics-locomotion.md", "physics-manipulation.md", "performance.md"])
def test_docs_exist_and_point_only_inside_the_repository(doc):
    text = (ROOT.parent / "docs" / doc).read_text()
    assert "shared/" not in text, f"{doc} sends readers outside the repository"


def test_readme_and_code_point_only_inside_the_repository():
    for f in [ROOT.parent / "README.md", *FILES]:
        assert "shared/spec" not in f.read_text(), f
