"""How the report names and colours each algorithm."""

__all__ = ["NAMES", "COLOURS", "label"]

NAMES = {"gc-pfo": "GC-PFO", "pfo": "PFO", "sgd": "SGD", "adam": "Adam", "cma-es": "CMA-ES", "ga": "GA",
         "gc-pfo-no-p2": "GC-PFO w/o P2", "gc-pfo-no-p3": "GC-PFO w/o P3", "gc-pfo+": "GC-PFO+ (codescape)",
         "gc-pfo++": "GC-PFO++ (codescape)", "pfo-std": "PFO (standardised losses)",
         "guided-es": "Guided ES", "sep-cma-es": "Sep-CMA-ES", "asebo": "ASEBO"}
COLOURS = {"gc-pfo": "tab:red", "pfo": "tab:orange", "sgd": "tab:green", "adam": "tab:olive", "cma-es": "tab:blue",
           "ga": "tab:purple", "gc-pfo-no-p2": "tab:brown", "gc-pfo-no-p3": "tab:pink", "gc-pfo+": "tab:cyan",
           "gc-pfo++": "teal", "guided-es": "tab:gray", "sep-cma-es": "navy", "asebo": "gold"}


def label(algo: str) -> str:
    """How the report names ``algo`` (its own name where codescape has none for it); ``name@study``:
    ``name`` at that study's selection."""
    name, at, where = algo.partition("@")
    return f"{NAMES.get(name, name)} ({where} selection)" if at else NAMES.get(algo, algo)
