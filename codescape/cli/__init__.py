"""The ``codescape`` command: one module per subcommand, shared options in :mod:`.options`.

Each subcommand module defines ``add_parser(sub)`` (its arguments, with
``fn=run``) and ``run(args) -> int``. A subcommand whose module fails to import
stays listed; running it is an error that names the cause.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .options import use_all_cpu_cores

__all__ = ["main", "build_parser", "SUBCOMMANDS"]

#: subcommand -> (module, one-line help)
SUBCOMMANDS = {
    "tasks": ("tasks", "list the registered tasks"),
    "evaluate": ("evaluate", "evaluate a design (default: the nominal one) and optionally render it"),
    "render": ("render", "render a design as a GIF or a still"),
    "optimize": ("optimize", "search a task with an optimiser within a budget of evaluations"),
    "analyze": ("analyze", "sample regions along a PFO trajectory and characterise their gradients"),
    "plot": ("plot", "write every analysis figure (PNG and PDF) for analysis directories"),
    "reproduce": ("reproduce", "run the paper's study (smoke, laptop or paper scale) and write its report"),
}


def _unavailable(name: str, error: BaseException):
    def run(args) -> int:
        raise SystemExit(f"codescape: error: '{name}' is unavailable: {type(error).__name__}: {error}")

    return run


class HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless the help says it already or there is
    none worth saying (no value, a flag that is off, an empty list)."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (not action.option_strings or "default" in text or default is None or default is False
                or default == [] or default is argparse.SUPPRESS
                or isinstance(action, argparse._HelpAction)):
            return text
        return f"{text} (default: {default})"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="codescape", description="Robot co-design: tasks, optimisers, landscape analysis.")
    sub = p.add_subparsers(dest="cmd", required=True)
    for name, (module, help_) in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(f".{module}", __name__)
        except ImportError as e:
            s = sub.add_parser(name, help=f"{help_} (unavailable: {e})", add_help=False)
            s.add_argument("rest", nargs=argparse.REMAINDER)
            s.set_defaults(fn=_unavailable(name, e))
            continue
        mod.add_parser(sub.add_parser(name, help=help_, description=help_, formatter_class=HelpFormatter))
    return p


def main(argv=None) -> int:
    use_all_cpu_cores()
    from ..devices import enable_compilation_cache

    enable_compilation_cache()  # $CODESCAPE_JAX_CACHE or ~/.cache/codescape/jax; "off" disables
    args = build_parser().parse_args(argv)
    try:
        return int(args.fn(args) or 0)
    except (ValueError, OSError) as e:  # bad input, or a path that cannot be read or written
        print(f"codescape: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
