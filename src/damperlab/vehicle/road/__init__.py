# SPDX-License-Identifier: Apache-2.0
r"""Post inputs for the four-post rig, one module per road format.

Every input is a :class:`PostInput` (:mod:`.posts`): post displacement ``r`` (m, up
positive) and a consistent velocity ``rd`` for the posts FL, FR, RL, RR.

* :mod:`.posts`: the :class:`PostInput`, sweeps and sines, and the helpers that turn
  a measured displacement record into an input;
* :mod:`.iso8608`: ISO 8608 random roads;
* :mod:`.crg`: OpenCRG road surfaces;
* :mod:`.rpc3`: RPC III drive files (MTS ``.rsp``/``.rpc``/``.drv``);
* :mod:`.csvfile`: post displacements from CSV;
* :mod:`.spec`: the command-line input spec (:func:`parse_input`).

Their public inputs are re-exported here (``road.iso8608("C", 20.0, 5.0)``).
"""

from .crg import CRG, crg_tracks, from_crg, read_crg
from .csvfile import from_csv
from .iso8608 import ISO8608_GD_N0, ISO8608_N0, iso8608, spatial_psd_class
from .posts import POSTS, PostInput, RoadError, sine, sweep, taper
from .rpc3 import from_rsp, read_rsp, write_rsp
from .spec import parse_input

__all__ = [
    "POSTS",
    "ISO8608_GD_N0",
    "ISO8608_N0",
    "RoadError",
    "PostInput",
    "taper",
    "sweep",
    "sine",
    "iso8608",
    "spatial_psd_class",
    "CRG",
    "read_crg",
    "crg_tracks",
    "from_crg",
    "write_rsp",
    "read_rsp",
    "from_rsp",
    "from_csv",
    "parse_input",
]
