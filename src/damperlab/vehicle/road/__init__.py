"""Post inputs for the rig, one module per road format."""

from .posts import (
    PostInput, POSTS, RoadError, sweep, sine, iso8608, read_crg, CRG, crg_tracks, from_crg,
    read_rsp, write_rsp, from_rsp, from_csv, parse_input, taper, spatial_psd_class,
    ISO8608_GD_N0,
)

__all__ = [
    "PostInput",
    "POSTS",
    "RoadError",
    "sweep",
    "sine",
    "iso8608",
    "read_crg",
    "CRG",
    "crg_tracks",
    "from_crg",
    "read_rsp",
    "write_rsp",
    "from_rsp",
    "from_csv",
    "parse_input",
    "taper",
    "spatial_psd_class",
    "ISO8608_GD_N0",
]
