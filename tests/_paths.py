# SPDX-License-Identifier: Apache-2.0
"""Where the tests find data that is not in the repository.

The project's shared folder holds real dyno runs and a measured road that must
not be committed (no licence, or too large). It is ``$DAMPERLAB_SHARED``, else a
sibling ``shared`` directory found by walking up from the tests (``../shared``
beside the checkout in CI). Tests that need it skip cleanly when it is absent.
"""

import os
from pathlib import Path


def shared_dir():
    env = os.environ.get("DAMPERLAB_SHARED")
    if env:
        return Path(env)
    for p in Path(__file__).resolve().parents:
        if (p / "shared").is_dir():
            return p / "shared"
    return None


def shared_file(*parts):
    """A file under the shared folder, or None when it is absent."""
    sh = shared_dir()
    p = sh.joinpath(*parts) if sh else None
    return p if p and p.is_file() else None


def ttx_runs():
    """All TTX25 dyno runs (CSV), sorted; empty when the shared data is absent."""
    sh = shared_dir()
    d = sh / "data" / "dyno" / "ohlins_ttx25" / "runs" if sh else None
    return sorted(d.glob("*.csv")) if d and d.is_dir() else []


def ttx_run(name):
    """One TTX25 run by file name, or None."""
    return shared_file("data", "dyno", "ohlins_ttx25", "runs", name)
