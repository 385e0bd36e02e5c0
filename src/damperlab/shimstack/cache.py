# SPDX-License-Identifier: Apache-2.0
"""A user cache of solved lift tables, keyed by the content of their stack.

Solving the shim stacks of a damper costs a few tenths of a second (the plate
model and the contact tracing, plus importing scipy for them); a command that
runs the same damper again reads the solved tables instead.

* Folder: ``$DAMPERLAB_CACHE``, else ``$XDG_CACHE_HOME/damperlab``, else
  ``~/.cache/damperlab``.
* Key: SHA-256 of the canonical stack data (every :class:`Stack` field that
  enters the solution, floats by ``repr``: exact), the table's ``dp_max_Pa``
  and ``n_elements``, and :data:`SOLVER_VERSION`.  A change of any of them is
  a new entry; nothing is ever invalidated in place.
* Entries are JSON, written atomically (temporary file + ``os.replace``), so
  a reader never sees half an entry.  An entry that does not parse, or whose
  stored key differs from the requested one, is recomputed and rewritten,
  never trusted.
* ``DAMPERLAB_NO_CACHE=1`` (or :func:`set_enabled` ``(False)``, the CLI's
  ``--no-cache``) disables reading and writing.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

SOLVER_VERSION = "lift-table-1"
"""Bumped whenever :func:`damperlab.shimstack.lift_table` can give a different table for the same stack."""

_enabled = True


def set_enabled(flag: bool) -> None:
    """Turn the cache on or off for this process (the CLI's ``--no-cache``)."""
    global _enabled
    _enabled = bool(flag)


def enabled() -> bool:
    """Whether lift tables are read from and written to the cache."""
    return _enabled and os.environ.get("DAMPERLAB_NO_CACHE", "").strip() not in ("1", "true", "yes")


def cache_dir() -> Path:
    """The cache folder (not created here)."""
    env = os.environ.get("DAMPERLAB_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "damperlab"


def _canonical(obj):
    """JSON-able canonical form; floats by repr so equal stacks give equal text."""
    if dataclasses.is_dataclass(obj):
        return {f.name: _canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.compare}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, float):
        return repr(obj)
    return obj


def stack_key(stack, dp_max_Pa: float, n_elements: int) -> str:
    """SHA-256 hex key of a stack's content, the table range and :data:`SOLVER_VERSION`."""
    data = {
        "stack": _canonical(stack),
        "dp_max_Pa": repr(float(dp_max_Pa)),
        "n_elements": int(n_elements),
        "solver": SOLVER_VERSION,
    }
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _to_json(table) -> dict:
    return {
        "dp_Pa": table.dp_Pa.tolist(),
        "lift_m": table.lift_m.tolist(),
        "breakpoints_Pa": table.breakpoints_Pa.tolist(),
        "contact_sets": [[list(p) for p in cs] for cs in table.contact_sets],
        "seat_closed": np.asarray(table.seat_closed, bool).tolist(),
        "on_stop": np.asarray(table.on_stop, bool).tolist(),
        "contact_radii_m": [[[list(k), [float(r) for r in v]] for k, v in d.items()] for d in table.contact_radii_m],
        "events_Pa": np.asarray(table.events_Pa, float).tolist(),
    }


def _from_json(d: dict):
    from .contact import LiftTable

    dp = np.array(d["dp_Pa"], float)
    lift = np.array(d["lift_m"], float)
    n = len(dp) - 1
    sets = [tuple(tuple(int(i) for i in p) for p in cs) for cs in d["contact_sets"]]
    radii = [{tuple(int(i) for i in k): tuple(float(r) for r in v) for k, v in seg} for seg in d["contact_radii_m"]]
    seat = np.array(d["seat_closed"], bool)
    stop = np.array(d["on_stop"], bool)
    ok = (
        n >= 1
        and len(lift) == n + 1
        and len(sets) == n
        and len(radii) == n
        and len(seat) == n
        and len(stop) == n
        and np.all(np.isfinite(dp))
        and np.all(np.isfinite(lift))
        and np.all(np.diff(dp) > 0)
    )
    if not ok:
        raise ValueError("inconsistent cache entry")
    return LiftTable(
        dp, lift, np.array(d["breakpoints_Pa"], float), sets, seat, stop, radii, np.array(d["events_Pa"], float)
    )


def load(key: str):
    """The cached table for *key*, or None when absent, disabled or corrupt."""
    if not enabled():
        return None
    path = cache_dir() / f"{key}.json"
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
        if d.get("key") != key:
            return None
        return _from_json(d["table"])
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None


def store(key: str, table) -> None:
    """Write *table* under *key* atomically; a cache that cannot be written is skipped silently."""
    if not enabled():
        return
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{key[:16]}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump({"key": key, "table": _to_json(table)}, f)
            os.replace(tmp, folder / f"{key}.json")
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        pass


def cached_lift_table(stack, dp_max_Pa: float = 200e5, n_elements: int | None = None):
    """:func:`~damperlab.shimstack.lift_table` through the cache.

    Returns the same table as ``lift_table(stack, dp_max_Pa, n_elements)``
    (the cache stores every float exactly: JSON floats round-trip by repr).
    """
    from .contact import lift_table
    from .plate import DEFAULT_ELEMENTS

    n = DEFAULT_ELEMENTS if n_elements is None else int(n_elements)
    key = stack_key(stack, dp_max_Pa, n)
    hit = load(key)
    if hit is not None:
        return hit
    table = lift_table(stack, dp_max_Pa, n)
    store(key, table)
    return table
