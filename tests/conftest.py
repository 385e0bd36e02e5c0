# SPDX-License-Identifier: Apache-2.0
"""Test-wide settings: the lift-table cache lives in a temporary folder, never the user's."""

import os
import tempfile

import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_lift_table_cache():
    """Every test (and every subprocess it starts) uses a fresh cache folder."""
    old = os.environ.get("DAMPERLAB_CACHE")
    with tempfile.TemporaryDirectory(prefix="damperlab-cache-") as d:
        os.environ["DAMPERLAB_CACHE"] = d
        yield d
    if old is None:
        os.environ.pop("DAMPERLAB_CACHE", None)
    else:
        os.environ["DAMPERLAB_CACHE"] = old
