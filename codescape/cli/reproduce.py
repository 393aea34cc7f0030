"""``codescape reproduce``: the paper's study at one of three scales, resumable, with its report."""

from __future__ import annotations


def add_parser(p):
    from ..study.scales import PARTS, SCALES, TASKS

    p.add_argument("--scale", default="smoke", choices=list(SCALES),
                   help="smoke: every part in minutes; laptop: the whole study reduced (about 2 hours on 2 cores with the peers); "
                        "paper: the paper's sizes; paper-locomotion: the paper's sizes on the two locomotion tasks")
    p.add_argument("--out", default=None, help="study directory (default runs/study-<scale>); rerun to resume")
    p.add_argument("--only", action="append", default=[], metavar="PART_OR_TASK",
                   help=f"restrict to parts ({', '.join(PARTS)}) and/or tasks ({', '.join(TASKS)}); repeatable or "
                        "comma-separated")
    p.add_argument("--executor", default="in-process", choices=["in-process", "ray"],
                   help="where cells run: this process, or a Ray cluster (pip install -e '.[ray]')")
    p.add_argument("--address", default=None, help="Ray cluster: auto (a running cluster), HOST:PORT, or none to "
                                                    "start a local one")
    p.add_argument("--storage", default="stream", choices=["stream", "shared"],
                   help="Ray: workers send their files back to this process (stream) or write the study directory "
                        "themselves (shared; every node must mount it at the same path)")
    p.add_argument("--retries", type=int, default=2, help="Ray: resubmissions of a cell that raised")
    p.add_argument("--num-cpus", type=float, default=1.0, help="Ray: CPUs per cell")
    p.add_argument("--num-gpus", type=float, default=0.0, help="Ray: GPUs per cell (below 1: cells share a GPU)")
    p.add_argument("--memory", type=float, default=None, help="Ray: memory per cell in GiB")
    p.add_argument("--gpu-memory-fraction", type=float, default=None,
                   help="Ray: XLA_PYTHON_CLIENT_MEM_FRACTION of GPU cells (set it when cells share a GPU)")
    p.add_argument("--pack", type=int, default=0, metavar="N",
                   help="run up to N runs that differ only in seed and one numeric hyperparameter as one "
                        "optimize_many program (fills a GPU; 0: every run alone)")
    p.add_argument("--results", default=None, metavar="DIR",
                   help="a results store (e.g. docs/results/paper-locomotion): its finished cells are taken as done, "
                        "and every cell that finishes, and the report, are written to it in a compact form")
    p.add_argument("--commit", action="store_true", help="with --results: git-commit the store after each cell")
    p.add_argument("--algorithm", action="append", default=[], metavar="NAME",
                   help="add an algorithm to the study (a name, or module.path:ClassName): its benchmark grid on every "
                        "task and the parts that take it at its selected setting; with --results only its cells run "
                        "(repeatable; docs/your-algorithm.md)")
    p.add_argument("--no-report", action="store_true", help="run the cells only")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(fn=run)


def run(args) -> int:
    from ..study import reproduce

    out = args.out or f"runs/study-{args.scale}"
    executor = None
    if args.executor == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise ValueError("--executor ray needs Ray: pip install -e '.[ray]'")
        from ..study.ray_executor import RayExecutor

        res = {"num_cpus": args.num_cpus, "num_gpus": args.num_gpus}
        if args.memory:
            res["memory"] = int(args.memory * 2**30)
        executor = RayExecutor(address=args.address, storage=args.storage, retries=args.retries, resources=res,
                               gpu_memory_fraction=args.gpu_memory_fraction)
    if args.commit and not args.results:
        raise ValueError("--commit needs --results DIR (the store to commit)")
    r = reproduce(args.scale, out, only=args.only, executor=executor, progress=not args.quiet,
                  report=not args.no_report, pack=args.pack, results=args.results, commit=args.commit,
                  algorithms=args.algorithm)
    n_failed = len(r["failed"])
    print(f"study '{args.scale}': {len(r['cells'])} cells finished, {n_failed} failed; wrote {out}/cells/"
          + (f", {r['report']} and {out}/report.md" if r["report"] else ""))
    return 1 if n_failed else 0
