"""How the report names and colours each algorithm: what its class declares
(:attr:`~codescape.optim.base.Algorithm.label`, ``colour``), its own name otherwise."""

from ..optim.registry import registered

__all__ = ["label", "colour", "EXTRA"]

#: labels of the configurations the report cites that are settings, not algorithms
EXTRA = {"pfo-std": "PFO (standardised losses)"}


def label(algo: str) -> str:
    """How the report names ``algo``: its class's ``label`` where it is registered (nothing is
    imported to name it), its own name otherwise; ``name@study``:
    ``name`` at that study's selection."""
    name, at, where = algo.partition("@")
    if at:
        return f"{label(name)} ({where} selection)"
    cls = registered(algo)
    return (cls.label or cls.name) if cls is not None else EXTRA.get(algo, algo)


def colour(algo: str) -> str | None:
    """``algo``'s colour in the figures (None: the plotting library's next)."""
    cls = registered(algo)
    return cls.colour if cls is not None else None
