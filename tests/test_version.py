# SPDX-License-Identifier: Apache-2.0
"""The version has one source (``DL_VERSION`` in the core's header).

Expected value: the installed distribution's metadata, which pyproject.toml
reads from the same header, so the package, the core library and the wheel
agree by construction; this test catches a build that drifts from it.
"""

import importlib.metadata

import damperlab
from damperlab import _core


def test_one_version_source():
    assert damperlab.__version__ == _core.version
    assert importlib.metadata.version("damperlab") == _core.version
