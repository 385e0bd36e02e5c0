# SPDX-License-Identifier: Apache-2.0
"""damperlab: physical, fast simulation models of automotive shock absorbers.

The design-time Python (definitions, geometry, shim stacks, calibration,
reports) feeds one flat parameter block to the C core, which owns the
equations of motion and the stiff integrator.

The public names are loaded on first use (PEP 562 ``__getattr__``), so that
``import damperlab.cli`` for ``damperlab --help`` loads neither the core
library nor the model.
"""

from .errors import DamperlabError, DefinitionError, MeasurementError

__all__ = ["Damper", "Result", "Definition", "DamperlabError", "DefinitionError", "MeasurementError", "__version__"]

_LAZY = {
    "Damper": ("model", "Damper"),
    "Result": ("model", "Result"),
    "Definition": ("definition", "Definition"),
    "__version__": ("_core", "version"),
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(f".{mod}", __name__), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
