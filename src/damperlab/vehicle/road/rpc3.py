# SPDX-License-Identifier: Apache-2.0
"""Four-post inputs from RPC III drive files (MTS ``.rsp``/``.rpc``/``.drv``).

The file format is :mod:`damperlab.io.rpc3`'s; here the channels become posts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import MeasurementError
from ...io import rpc3
from ...io.rpc3 import read_rsp
from .posts import POSTS, UNIT_SCALE, PostInput, from_post_displacement, map_channels

__all__ = ["write_rsp", "read_rsp", "from_rsp"]


def write_rsp(path, channels, dt, names=None, units="mm", **kw):
    """:func:`damperlab.io.rpc3.write_rsp` with the posts' names (``FL FR RL RR``) as the
    default channel names of a four-channel file."""
    data = np.atleast_2d(np.asarray(channels, float))
    if names is None and data.shape[1] == 4:
        names = list(POSTS)
    return rpc3.write_rsp(path, data, dt, names=names, units=units, **kw)


def from_rsp(path, cutoff_hz=40.0, fade_s=0.5) -> PostInput:
    """Four-post input from an RPC III drive/response file of post displacements.

    Channels are mapped to posts by name (``FL``/``LF``/``front_left`` ...) or, with exactly
    four channels, in order; units from ``UNITS.CHAN_i`` (m, mm, cm, in; default mm).
    Velocity is the derivative of a cubic spline through the displacement after a
    zero-phase low-pass at ``cutoff_hz``.
    """
    d = read_rsp(path)
    cols = map_channels(d["names"], path)
    r = np.empty((d["data"].shape[0], 4))
    for j, c in enumerate(cols):
        u = d["units"][c].strip().lower() or "mm"
        if u not in UNIT_SCALE:
            raise MeasurementError(
                str(path), None, d["names"][c], f"unit {u!r} is not a displacement unit ({', '.join(UNIT_SCALE)})"
            )
        r[:, j] = d["data"][:, c] * UNIT_SCALE[u]
    t = np.arange(r.shape[0]) * d["dt"]
    return from_post_displacement(t, r, f"rsp_{Path(path).stem}", dict(kind="rsp", file=str(path)), cutoff_hz, fade_s)
