"""Re-report committed stores with the current code and compare leaf by leaf with their committed
``summary.json`` (a refactor that must not move a number runs this before it lands).

    python benchmarks/rereport.py laptop paper-locomotion     # exit 1 on any difference

Timing leaves (``PROVENANCE`` of ``tests/test_pipeline.py``: the report's commit, the machine) are
left out; every other number and string must be equal.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_pipeline import numbers  # noqa: E402

from codescape import io as cio  # noqa: E402
from codescape.study import committed, load_results, store, summarise  # noqa: E402


def main(names) -> int:
    moved = 0
    for name in names or ("laptop", "paper-locomotion"):
        t0 = time.time()
        src = ROOT / "docs" / "results" / name
        with tempfile.TemporaryDirectory() as tmp:
            got = summarise(load_results(store.checkout(src, Path(tmp) / "study")), committed(name))
        diff = numbers(cio.load_json(src / "summary.json"), got)
        moved += len(diff)
        print(f"{name}: {len(diff)} leaves differ ({time.time() - t0:.0f} s)" + "".join(f"\n  {d}" for d in diff[:20]))
    return 1 if moved else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
