# SPDX-License-Identifier: Apache-2.0
"""A TOML writer for the small subset that definition files use.

:mod:`tomllib` reads TOML but does not write it; :func:`toml_dumps` writes
nested tables, arrays of tables and scalars/arrays of scalars, in an order
that parses back into the same dict.  :func:`toml_update` writes new values
into the parsed text of a source file instead (:mod:`tomlkit`), so that its
comments, which carry the provenance of the numbers, and its layout are kept.
"""

from __future__ import annotations

import json
import math

__all__ = ["toml_dumps", "toml_update"]


def _toml_key(k):
    import re

    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v!r} to TOML")
        r = repr(v)
        return r if ("." in r or "e" in r or "inf" in r) else r + ".0"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def toml_dumps(data: dict, header: str = "") -> str:
    """Write nested tables, arrays of tables and scalars/arrays of scalars as TOML.

    Scalars of a table come first, then its sub-tables (``[a.b]``), then its
    arrays of tables (``[[a.c]]``), recursively, so the output parses back
    into the same dict with :mod:`tomllib`.
    """
    lines = [("# " + ln if ln else "#") for ln in header.splitlines()] if header else []

    def emit(table, prefix, aot=False):
        scal = {
            k: v
            for k, v in table.items()
            if not isinstance(v, dict) and not (isinstance(v, list) and v and isinstance(v[0], dict))
        }
        subs = {k: v for k, v in table.items() if isinstance(v, dict)}
        arrs = {k: v for k, v in table.items() if isinstance(v, list) and v and isinstance(v[0], dict)}
        if prefix and (scal or aot or not (subs or arrs)):
            lines.append("")
            lines.append(f"[[{prefix}]]" if aot else f"[{prefix}]")
        for k, v in scal.items():
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs.items():
            emit(v, f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k))
        for k, v in arrs.items():
            for item in v:
                emit(item, f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k), aot=True)

    emit(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def _merge(node, data: dict) -> None:
    """Make the tomlkit table *node* hold *data*, touching only the values that differ."""
    for k in [k for k in node.keys() if k not in data]:
        del node[k]
    for k, v in data.items():
        old = node.get(k) if k in node else None
        if isinstance(v, dict) and old is not None and hasattr(old, "keys"):
            _merge(old, v)
        elif (
            isinstance(v, list)
            and v
            and all(isinstance(x, dict) for x in v)
            and isinstance(old, list)
            and len(old) == len(v)
            and all(hasattr(x, "keys") for x in old)
        ):
            for o, x in zip(old, v):
                _merge(o, x)
        elif old is None or old != v or (type(old) is not type(v) and not isinstance(old, type(v))):
            node[k] = v


def toml_update(source_text: str, data: dict, header: str = "") -> str:
    """The TOML text *source_text* with its values replaced by *data*, comments kept.

    Keys of the source that *data* lacks are removed and new keys are added
    to their table; a value equal to the source's keeps its original text
    (and trailing comment).  ``header`` lines are prepended as ``#`` comments.

    Parameters
    ----------
    source_text : str
        The file the definition was read from.
    data : dict
        The values to write (as :mod:`tomllib` would read them back).
    header : str
        Comment lines put above the source's own comments.
    """
    import tomlkit

    doc = tomlkit.parse(source_text)
    _merge(doc, data)
    text = tomlkit.dumps(doc)
    if header:
        text = "\n".join("# " + ln if ln else "#" for ln in header.splitlines()) + "\n#\n" + text
    return text
