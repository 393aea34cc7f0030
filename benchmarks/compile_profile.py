"""Where the test suite's time goes: a pytest plugin that records every XLA compilation per test.

    PYTHONPATH=benchmarks python -m pytest -q -n 2 -p compile_profile     # writes compile-profile-*.jsonl
    python benchmarks/compile_profile.py                                  # sums them by program and by test

Each line of ``compile-profile-<pid>.jsonl`` (in the working directory, one file per worker) is one
compilation: the test, the program's name and its seconds (jax's own ``jax_log_compiles`` lines).
"""

from __future__ import annotations

import collections
import glob
import json
import logging
import os
import re
import sys

_CURRENT = {"test": "(collection)"}
_PATTERN = re.compile(r"Finished XLA compilation of (.*) in ([\d.e-]+) sec")


class _Handler(logging.Handler):
    def __init__(self, out):
        super().__init__(logging.DEBUG)
        self.out = out

    def emit(self, record):
        m = _PATTERN.search(record.getMessage())
        if m:
            self.out.write(json.dumps({"test": _CURRENT["test"], "program": m.group(1), "s": float(m.group(2))}) + "\n")
            self.out.flush()


def pytest_configure(config):
    import jax

    jax.config.update("jax_log_compiles", True)
    handler = _Handler(open(f"compile-profile-{os.getpid()}.jsonl", "a"))
    for name in ("jax._src.dispatch", "jax._src.interpreters.pxla", "jax._src.compiler"):
        log = logging.getLogger(name)
        log.addHandler(handler)
        log.setLevel(logging.DEBUG)
        log.propagate = False


def pytest_runtest_setup(item):
    _CURRENT["test"] = item.nodeid


def main() -> int:
    rows = [json.loads(line) for f in glob.glob("compile-profile-*.jsonl") for line in open(f)]
    if not rows:
        print("no compile-profile-*.jsonl here: run the suite with -p compile_profile first")
        return 1
    for key in ("program", "test"):
        total, count = collections.Counter(), collections.Counter()
        for r in rows:
            total[r[key]] += r["s"]
            count[r[key]] += 1
        print(f"\nby {key} (of {sum(total.values()):.0f} s in {len(rows)} compilations)")
        for k, s in total.most_common(25):
            print(f"{s:8.1f} s {count[k]:5d}  {k}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
