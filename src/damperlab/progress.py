# SPDX-License-Identifier: Apache-2.0
"""Progress bars for long commands: on stderr when it is a terminal, silent otherwise.

A bar shows the count done of the total, the rate and the time left (ETA),
by :mod:`tqdm`.  When stderr is not a terminal (a pipe, a log file, a test)
nothing is printed, so ``--json`` output and logs stay clean.
"""

from __future__ import annotations

import sys


class _Silent:
    """The bar when none is shown: the same calls, no output."""

    def update(self, n=1):
        pass

    def set_postfix_str(self, s="", refresh=True):
        pass

    def refresh(self):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def bar(total: int, desc: str, unit: str = "it", enabled: bool = True, file=None):
    """A progress bar of ``total`` steps on ``file`` (stderr) when it is a terminal.

    Parameters
    ----------
    total : int
        Steps to go (runs, communication steps, platforms).
    desc : str
        Label in front of the bar.
    unit : str
        What one step is.
    enabled : bool
        False: never show one.
    file : file, optional
        Where the bar goes (default: ``sys.stderr``).

    Returns
    -------
    object with ``update(n)``, ``set_postfix_str(s)``, ``refresh()``, ``close()``; a context manager.
    """
    stream = sys.stderr if file is None else file
    isatty = getattr(stream, "isatty", None)
    if not enabled or not (callable(isatty) and isatty()):
        return _Silent()
    from tqdm import tqdm

    return tqdm(total=int(total), desc=desc, unit=unit, file=stream, leave=False, dynamic_ncols=True, mininterval=0.2)
