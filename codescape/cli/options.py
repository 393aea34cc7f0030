"""Options every subcommand shares: ``--set key=value``, the task, the CPU devices."""

from __future__ import annotations

import os

__all__ = ["use_all_cpu_cores", "add_set", "add_task", "parse_sets", "make_task", "split_sets"]


def use_all_cpu_cores():
    """On CPU, expose one XLA host device per core (at most 8) so batched
    evaluation shards over all of them. Respects an explicit setting."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags or os.environ.get("CODESCAPE_NO_HOST_DEVICES"):
        return
    n = min(os.cpu_count() or 1, 8)
    if n > 1:
        os.environ["XLA_FLAGS"] = (flags + f" --xla_force_host_platform_device_count={n}").strip()


def add_set(p, help: str = "a task configuration key (steps=400, dt=0.002); repeatable"):
    p.add_argument("--set", action="append", metavar="KEY=VALUE", default=[], help=help)


def add_task(p, default: str | None = "locomotion_84"):
    p.add_argument("--task", default=default, required=default is None, help="task name (see `codescape tasks`)")


def parse_sets(items) -> dict[str, str]:
    """``["k=v", ...]`` -> ``{"k": "v"}``; a malformed item is an error."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set takes key=value, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def make_task(name: str, sets: dict):
    from .. import tasks

    return tasks.make(name, **sets)


def split_sets(algo: str, sets: dict) -> tuple[dict, dict]:
    """Split ``--set`` pairs into (algorithm hyperparameters, task configuration);
    a key neither owns is an error that lists both sets of valid keys."""
    from .. import optim

    hp_keys = set(optim.hyperparameters(algo)) - {"population", "iterations"}
    hp = {k: v for k, v in sets.items() if k in hp_keys}
    return hp, {k: v for k, v in sets.items() if k not in hp_keys}
