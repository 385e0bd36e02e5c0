# SPDX-License-Identifier: Apache-2.0
"""The input spec of the rig command line (``sweep``, ``iso8608:C@20``, a file, ...)."""

from __future__ import annotations

from ...errors import DamperlabError
from .crg import from_crg
from .csvfile import from_csv
from .iso8608 import iso8608
from .posts import PostInput, RoadError, sine, sweep
from .rpc3 import from_rsp

__all__ = ["parse_input"]


def parse_input(spec: str, vehicle=None, duration_s=None, sample_rate_hz=1000.0, seed=0) -> PostInput:
    """Build an input from a CLI string.

    ``sweep`` | ``sweep:F0-F1@V`` (Hz, m/s) | ``sine:AMP_MM@FREQ_HZ`` | ``iso8608:C@20``
    (class at a speed in m/s) | ``crg:PATH@SPEED_M_S`` | ``rsp:PATH`` | ``csv:PATH``.
    The vehicle supplies wheelbase and track for road inputs.
    """
    wb = vehicle.wheelbase_m if vehicle is not None else 2.7
    tr = vehicle.track_m if vehicle is not None else 1.55
    kind, _, rest = spec.partition(":")
    kind = kind.strip().lower()
    try:
        if kind == "sweep":
            f0, f1, V = 1.0, 25.0, 0.1
            if rest:
                fr, _, vv = rest.partition("@")
                f0, f1 = (float(x) for x in fr.split("-"))
                V = float(vv) if vv else V
            return sweep(f0, f1, V, duration_s or 30.0, sample_rate_hz)
        if kind == "sine":
            a, f = rest.split("@")
            return sine(float(a), float(f), duration_s or 5.0, sample_rate_hz)
        if kind == "iso8608":
            c, _, v = rest.partition("@")
            return iso8608(c, float(v) if v else 20.0, duration_s or 20.0, wb, tr, sample_rate_hz, seed)
        if kind == "crg":
            p, _, v = rest.rpartition("@")
            if not p:
                raise RoadError(f"--input {spec!r}: give crg:PATH@SPEED_M_S")
            return from_crg(p, float(v), duration_s, wb, tr, sample_rate_hz)
        if kind == "rsp":
            return from_rsp(rest)
        if kind == "csv":
            return from_csv(rest)
    except ValueError as exc:
        if isinstance(exc, DamperlabError):
            raise
        raise RoadError(f"--input {spec!r}: {exc}") from None
    raise RoadError(
        f"--input {spec!r}: use sweep, sweep:F0-F1@V, sine:AMP_MM@F, iso8608:CLASS@SPEED_M_S, "
        "crg:PATH@SPEED_M_S, rsp:PATH or csv:PATH"
    )
