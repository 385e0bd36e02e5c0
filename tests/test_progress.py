# SPDX-License-Identifier: Apache-2.0
"""Progress bars: count of total and ETA on a terminal, nothing otherwise."""

import io
import re

from damperlab import dyno
from damperlab.model import Damper
from damperlab.progress import bar


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_bar_on_a_terminal_shows_total_and_eta():
    f = Tty()
    with bar(16, "dyno", unit="run", file=f) as b:
        for _ in range(8):
            b.update(1)
        b.refresh()  # draw now (the bar redraws at most every 0.2 s by itself)
    text = f.getvalue()
    assert "dyno" in text and "8/16" in text
    assert re.search(r"8/16 \[\d\d:\d\d<\d\d:\d\d", text), text  # elapsed<remaining: the ETA


def test_bar_is_silent_off_a_terminal():
    f = io.StringIO()
    with bar(16, "dyno", file=f) as b:
        b.update(16)
    assert f.getvalue() == ""
    g = Tty()
    with bar(16, "dyno", file=g, enabled=False) as b:
        b.update(16)
    assert g.getvalue() == ""


def test_dyno_shows_its_runs_on_a_terminal(monkeypatch):
    f = Tty()
    monkeypatch.setattr("sys.stderr", f)
    res = dyno.run(Damper.load("damper_b"), cycles=1, settle_cycles=0, samples_per_cycle=40, plots=False)
    n = len(res.runs)
    assert f"0/{n} [" in f.getvalue() and "run/s" in f.getvalue()  # a tqdm bar of the runs
