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


def test_rig_shows_its_steps_with_eta_on_a_terminal(monkeypatch):
    from damperlab import vehicle
    from damperlab.vehicle import road

    f = Tty()
    monkeypatch.setattr("sys.stderr", f)
    car = vehicle.Vehicle.quarter_car(300.0, 40.0, 25e3, 230e3)
    res = vehicle.simulate(car, [vehicle.LinearDamper(1500.0)], road.sine(5.0, 2.0, 1.0), 1e-3, progress=True)
    n = res.t.size - 1
    text = f.getvalue()
    assert "rig linear" in text and f"/{n} [" in text  # the total of communication steps
    assert re.search(rf"\d+/{n} \[\d\d:\d\d<\d\d:\d\d", text), text  # elapsed<remaining: the ETA
    g = io.StringIO()
    monkeypatch.setattr("sys.stderr", g)
    vehicle.simulate(car, [vehicle.LinearDamper(1500.0)], road.sine(5.0, 2.0, 1.0), 1e-3, progress=True)
    assert g.getvalue() == ""  # silent off a terminal


def test_export_fmu_shows_its_build_steps_on_a_terminal(monkeypatch, tmp_path):
    import shutil

    import pytest

    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    from damperlab import fmu

    f = Tty()
    monkeypatch.setattr("sys.stderr", f)
    fmu.export("damper_b", tmp_path / "b.fmu", progress=True)
    text = f.getvalue()
    # linux64 only: compile, zip, check = 3 steps, each named while it runs
    assert "export-fmu" in text and "/3 [" in text
    for step in ("compile linux64", "zip", "check"):
        assert step in text, (step, text)
    assert re.search(r"\d/3 \[\d\d:\d\d<\d\d:\d\d", text), text  # elapsed<remaining: the ETA
