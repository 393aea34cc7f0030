"""Frozen configuration dataclasses: building them from flat ``key=value`` overrides.

A task's configuration nests its engine's (``LocomotionConfig.physics`` is a
:class:`codescape.physics.mass_spring.Config`). Users still write flat keys,
``tasks.make("locomotion_84", steps=200, dt=0.002)`` or ``--set dt=0.002``:
every key is routed to the one dataclass that owns it. A dotted key
(``physics.dt``) names the owner explicitly. An unknown key, or a flat key two
owners share, is an error that lists the valid keys.
"""

from __future__ import annotations

import dataclasses
from typing import Any

__all__ = ["coerce", "build", "flat_keys", "to_dict", "from_dict"]


def _type_name(field: dataclasses.Field) -> str:
    t = field.type
    return t if isinstance(t, str) else getattr(t, "__name__", str(t))


def coerce(field: dataclasses.Field, value):
    """Coerce a string (from the command line) to the field's declared type."""
    if not isinstance(value, str):
        return value
    typ = _type_name(field).replace(" | None", "")
    if value.lower() == "none" and "None" in _type_name(field):
        return None
    if typ == "bool":
        if value.lower() in ("1", "true", "yes", "on"):
            return True
        if value.lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{field.name} takes true/false, got {value!r}")
    try:
        if typ == "int":
            return int(value)
        if typ == "float":
            return float(value)
    except ValueError:
        raise ValueError(f"{field.name} takes a number ({typ}), got {value!r}") from None
    return value


def _nested(cls) -> dict[str, type]:
    """Fields of ``cls`` whose default is itself a config dataclass: name -> class."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default_factory is not dataclasses.MISSING:
            d = f.default_factory()
            if dataclasses.is_dataclass(d):
                out[f.name] = type(d)
    return out


def _owners(cls) -> dict[str, list[tuple[str | None, dataclasses.Field]]]:
    """Flat key -> [(owning nested field or None for ``cls`` itself, field)]."""
    nested = _nested(cls)
    owners: dict[str, list] = {}
    for f in dataclasses.fields(cls):
        if f.name not in nested:
            owners.setdefault(f.name, []).append((None, f))
    for name, sub in nested.items():
        for f in dataclasses.fields(sub):
            owners.setdefault(f.name, []).append((name, f))
    return owners


def flat_keys(cls) -> list[str]:
    """Every key ``build(cls, ...)`` accepts without a dot, in declaration order."""
    return [k for k, o in _owners(cls).items() if len(o) == 1]


def build(cls, overrides: dict[str, Any], what: str = "config"):
    """``cls(...)`` with ``overrides`` (flat or dotted keys) routed to their owners.

    Raises:
      ValueError: for an unknown or ambiguous key (the message lists the valid keys).
    """
    nested = _nested(cls)
    owners = _owners(cls)
    top: dict[str, Any] = {}
    sub: dict[str, dict[str, Any]] = {n: {} for n in nested}
    unknown, ambiguous = [], []
    for key, value in overrides.items():
        if "." in key:
            head, tail = key.split(".", 1)
            fields = {f.name: f for f in dataclasses.fields(nested[head])} if head in nested else {}
            if tail not in fields:
                unknown.append(key)
                continue
            sub[head][tail] = coerce(fields[tail], value)
            continue
        found = owners.get(key, [])
        if not found:
            unknown.append(key)
        elif len(found) > 1:
            ambiguous.append(f"{key} (say {' or '.join(f'{o}.{key}' if o else key for o, _ in found)})")
        else:
            owner, f = found[0]
            (top if owner is None else sub[owner])[key] = coerce(f, value)
    if unknown or ambiguous:
        msg = []
        if unknown:
            msg.append(f"unknown key(s) {sorted(unknown)}")
        if ambiguous:
            msg.append(f"ambiguous key(s) {ambiguous}")
        raise ValueError(f"{'; '.join(msg)} for {what}; valid keys: {', '.join(flat_keys(cls))}")
    for name, sub_cls in nested.items():
        if sub[name]:
            top[name] = sub_cls(**sub[name])
    return cls(**top)


def to_dict(cfg) -> dict | None:
    """A config dataclass as a (nested) dict, or None."""
    return dataclasses.asdict(cfg) if dataclasses.is_dataclass(cfg) else None


def from_dict(cls, d: dict | None):
    """The inverse of :func:`to_dict`: ``cls`` from a (nested) dict, e.g. a run's record."""
    d = dict(d or {})
    for name, sub in _nested(cls).items():
        if isinstance(d.get(name), dict):
            d[name] = sub(**d[name])
    return cls(**d)
