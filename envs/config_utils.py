"""Frozen-dataclass configs: dotted overrides with type checks (shared by the envs and the trainer)."""

from __future__ import annotations

import dataclasses
from typing import Any


def replace_fields(config, overrides: dict[str, Any] | None, path: str = ""):
    """A copy of a frozen config dataclass with fields replaced.

    Keys may be dotted (``"agent.batch_size"``) to reach nested dataclass fields. Unknown keys and
    values of the wrong type raise ``KeyError`` / ``TypeError`` naming the full key. Ints are
    accepted for float fields and lists for tuple fields; nested dataclasses can also be given as
    mappings, or as a preset's name where the dataclass has a ``preset(name)`` classmethod (dotted
    keys given with it apply on top).
    """
    if not overrides:
        return config
    fields = {f.name for f in dataclasses.fields(config)}
    direct: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        head, _, rest = str(key).partition(".")
        full = f"{path}{head}"
        if head not in fields:
            known = ", ".join(sorted(fields))
            raise KeyError(f"unknown config key {full!r} for {type(config).__name__}; known: {known}")
        current = getattr(config, head)
        if rest or (dataclasses.is_dataclass(current) and isinstance(value, dict)):
            if not dataclasses.is_dataclass(current):
                raise KeyError(f"config key {full!r} has no sub-keys (it is a {type(current).__name__})")
            nested.setdefault(head, {}).update({rest: value} if rest else value)
        else:
            direct[head] = coerce(full, current, value)
    for head, sub in nested.items():
        direct[head] = replace_fields(direct.get(head, getattr(config, head)), sub, f"{path}{head}.")
    return dataclasses.replace(config, **direct)


def coerce(key: str, current: Any, value: Any) -> Any:
    """``value`` as the type of ``current`` (the field's default), or a TypeError naming ``key``."""
    expected = type(current)
    if dataclasses.is_dataclass(current):
        if isinstance(value, str) and hasattr(expected, "preset"):  # a named preset (``env.patient: NAME``)
            return expected.preset(value)
        if type(value) is not expected:
            raise TypeError(f"config key {key!r} expects a {expected.__name__} or a mapping, got {value!r}")
        return value
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if expected is tuple and isinstance(value, list | tuple):
        items = tuple(value)
        if current and not all(isinstance(v, type(current[0])) and not isinstance(v, bool) for v in items):
            raise TypeError(f"config key {key!r} expects a list of {type(current[0]).__name__}, got {value!r}")
        return items
    if not isinstance(value, expected) or (expected is int and isinstance(value, bool)):
        raise TypeError(f"config key {key!r} expects {expected.__name__}, got {type(value).__name__} {value!r}")
    return value


def field_docs(cls) -> dict[str, str]:
    """The comment that documents each field of a config dataclass: the trailing ``# ...`` on the
    field's line, else the comment lines right above it (the source is the single place of record)."""
    import inspect
    import io
    import tokenize

    source = inspect.getsource(cls)
    comments: dict[int, str] = {}
    code_lines: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string.lstrip("#").strip()
        elif tok.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT, tokenize.ENDMARKER):
            code_lines.add(tok.start[0])
    names = {f.name for f in dataclasses.fields(cls)}
    docs: dict[str, str] = {}
    for number, line in enumerate(source.splitlines(), start=1):
        name = line.strip().split(":", 1)[0]
        if name not in names or name in docs:
            continue
        if number in comments:
            docs[name] = comments[number]
            continue
        above, k = [], number - 1
        while k in comments and k not in code_lines:
            above.insert(0, comments[k])
            k -= 1
        docs[name] = " ".join(above)
    return docs
