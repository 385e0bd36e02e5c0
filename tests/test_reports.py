# SPDX-License-Identifier: Apache-2.0
"""The HTML reports: what each one holds, that it names no machine path, and that it
renders in a real browser with every figure drawn and no console error.

Each report is made once, by the command line (``cli.main``), from small inputs:
a two-run dyno program (one sine, a two-point frequency sweep), the dyno's own
run CSV and FVC as the "measured" run of ``compare`` and ``calibrate``, two
synthetic runs of damper B as a ``validate`` campaign, a short sweep on the
rig with the physical and the FVC damper, and a two-design sweep of the dyno program.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import browser
import damperlab
from damperlab import Damper, cli, dyno
from damperlab import calibrate as cal
from damperlab.report import command_line, parameters
from damperlab.vehicle import Vehicle, rig, road

REPO = Path(__file__).resolve().parents[1]

PROGRAM = """[program]
name = "tiny"
description = "one sine and a two-point frequency sweep"

[[runs]]
kind = "sine"
amplitude_mm = 10.0
frequency_hz = 3.0

[[runs]]
kind = "frequency_response"
amplitude_mm = 1.0
frequency_start_hz = 2.0
frequency_end_hz = 20.0
count = 2
"""


def _main(argv):
    assert cli.main([str(a) for a in argv]) == 0


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """``{kind: (report path, expected interactive figures, expected FVC tables)}`` for every report."""
    tmp = tmp_path_factory.mktemp("reports")
    prog = tmp / "tiny.toml"
    prog.write_text(PROGRAM)
    out = {}
    _main(["dyno", "damper_a", "--program", prog, "--out", tmp / "dyno"])
    # 3 runs -> 3 loop figures, the peak curve and the frequency response
    out["dyno"] = (tmp / "dyno" / "report.html", 5, 1)
    run = sorted((tmp / "dyno").glob("run*_10mm*.csv"))[0]
    _main(["compare", "damper_a", "--measured", run, "--fvc", tmp / "dyno" / "fvc.csv", "--out", tmp / "cmp"])
    out["compare"] = (tmp / "cmp" / "report.html", 2, 1)  # loops, time
    fit = ["--params", "friction.coulomb_N", "--no-delay", "--scheduler", "serial"]
    _main(["calibrate", "damper_a", "--measured", run, *fit, "--out", tmp / "cal"])
    out["calibrate"] = (tmp / "cal" / "report.html", 2, 1)  # loops, time of the one training run

    spec = dyno.RunSpec(11, 45.0, 3.0)  # thesis table 1, run 11
    lines = ["[campaign]", 'damper = "damper_b"', ""]
    for p in (6.0, 12.0):
        d = Damper.load("damper_b", {"gas.preload_bar_gauge": p})
        f = cal.synthetic_runs(d, [spec], tmp / "camp", 300.0, cycles=3, settle_cycles=1, seed=1, prefix=f"p{p:g}_")
        lines += ["[[runs]]", f'file = "{f[0].name}"', "[runs.set]", f'"gas.preload_bar_gauge" = {p}', ""]
    camp = tmp / "camp" / "campaign.toml"
    camp.write_text("\n".join(lines))
    _main(["validate", camp, *fit, "--no-bands", "--out", tmp / "val"])
    out["validate"] = (tmp / "val" / "report.html", 2, 2)  # one figure and one FVC per held-out run

    _main(
        ["rig", REPO / "vehicles" / "passenger_car.toml", "--damper", "damper_b", "--coupling", "native"]
        + ["--compare", "fvc", "--input", "sweep:2-8@0.1", "--duration-s", "4", "--out", tmp / "rig"]
    )
    # time histories, transmissibility, spectra; one FVC (damper B's) for the four corners
    out["rig"] = (tmp / "rig" / "report.html", 3, 1)
    _main(
        ["sweep", "damper_a", "--vary", "gas.preload_bar_gauge=4,8", "--program", prog, "--scheduler", "serial"]
        + ["--settle-cycles", "0", "--cycles", "1", "--out", tmp / "sweep"]
    )
    out["sweep"] = (tmp / "sweep" / "report.html", 1, 0)  # the F-v families; no one FVC of its own
    return out


KINDS = ("dyno", "compare", "calibrate", "validate", "rig", "sweep")


@pytest.mark.parametrize("kind", KINDS)
def test_report_has_contents_parameters_fvc_version_and_command(reports, kind):
    path, _, n_fvc = reports[kind]
    text = path.read_text()
    # the table of contents links every section, and every section is there
    links = re.findall(r"<nav class='toc'>.*?</nav>", text)[0]
    targets = re.findall(r"href='#([^']+)'", links)
    ids = re.findall(r"<section id='([^']+)'>", text)
    assert targets == ids and len(ids) >= 4
    # the damper's parameters with units from the schema
    assert re.search(r"<td>geometry\.bore_diameter_mm</td><td>[0-9.]+</td><td>mm</td>", text)
    assert re.search(r"<td>gas\.preload_bar_gauge</td><td>[0-9.]+</td><td>bar</td>", text)
    # the FVC table(s): velocity and force columns
    assert text.count("<th>velocity (m/s)</th><th>table force (N)</th>") == n_fvc
    assert f"damperlab {damperlab.__version__}" in text
    assert re.search(rf"<pre><code>damperlab {kind} ", text)


@pytest.mark.parametrize("kind", KINDS)
def test_report_names_no_machine_path(reports, kind):
    path, _, _ = reports[kind]
    text = path.read_text()
    for p in (path.parent.parent, Path.home(), REPO, Path.cwd()):
        assert str(p) not in text, f"{kind} report names {p}"
    assert not re.search(r"(/tmp/|/home/|/root/|/work/|[A-Z]:\\\\)", text)


def test_command_line_reduces_paths_to_file_names():
    argv = ["/usr/bin/damperlab", "rig", "car.toml", "--input", "crg:../shared/road/bb.crg@3", "--out", "/tmp/x/o"]
    assert command_line(argv) == "damperlab rig car.toml --input crg:bb.crg@3 --out o"
    assert command_line(["damperlab", "fvc", "--set", "a.b=dir/sub/f.csv", "two words"]) == (
        "damperlab fvc --set a.b=f.csv 'two words'"
    )


def test_parameters_list_every_value_with_its_schema_unit():
    d = Damper.load("ttx25")
    html = parameters(d.definition)
    # one row per value: the dotted keys a --set names, shim lists numbered
    assert "<td>valves.shim_c.stack.shims[0].od_mm</td><td>17</td><td>mm</td>" in html
    mu = d.definition.data["friction"]["coulomb_N_per_bar"]  # the file's value (0.47312 when written)
    assert f"<td>friction.coulomb_N_per_bar</td><td>{mu:g}</td><td>N/bar</td>" in html  # schema unit, not the name's
    assert "<td>oil.entrained_gas_fraction</td><td>0.001</td><td></td>" in html


def test_rig_transmissibility_only_over_the_excited_band():
    car = Vehicle.load(REPO / "vehicles" / "passenger_car.toml")
    inp = road.sweep(3.0, 9.0, 0.1, 4.0, 1000.0, posts=("RL", "RR"))
    res = rig.run(car, [Damper.load("damper_b")], inp, "linear")
    assert rig.excited_band(res) == (3.0, 9.0)  # the sweep's own range
    curves = rig.transmissibility_curves({"linear": res})["linear"]
    # evaluated at the nearest bin of the record's Fourier transform: within half a bin of the band's ends
    half_bin = 0.5 / (len(res.t) * res.comm_step_s)
    for k in ("body_f_hz", "wheel_f_hz"):
        f = np.asarray(curves[k])
        assert abs(f.min() - 3.0) <= half_bin and abs(f.max() - 9.0) <= half_bin
    # a random road excites no band of its own: no transmissibility
    other = rig.run(car, [Damper.load("damper_b")], road.iso8608("C", 20.0, 2.0), "linear")
    assert rig.excited_band(other) is None and rig.transmissibility_curves({"x": other}) is None


needs_chromium = pytest.mark.skipif(browser.chromium() is None, reason="no chromium (apt-get install chromium)")


@pytest.fixture(scope="module")
def rendered(reports, tmp_path_factory):
    """Every report opened in one headless Chromium, and the dyno report without its BokehJS."""
    text = reports["dyno"][0].read_text()
    head, rest = text.split("</style>", 1)
    broken = tmp_path_factory.mktemp("broken") / "report.html"
    broken.write_text(head + "</style>" + rest.split("</head>", 1)[1])
    pages = browser.open_reports([reports[k][0] for k in KINDS] + [broken])
    return dict(zip([*KINDS, "broken"], pages))


@needs_chromium
@pytest.mark.parametrize("kind", KINDS)
def test_report_renders_in_chromium(reports, rendered, kind):
    _, n_figures, _ = reports[kind]
    got = rendered[kind]
    assert got["errors"] == []
    # every interactive figure drew a canvas; every embedded picture decoded
    assert got["roots"] == n_figures and got["rendered"] == n_figures, got
    assert got["images_decoded"] == got["images"]
    assert got["toc_links"] and len(got["toc_links"]) == got["sections"]


@needs_chromium
def test_browser_check_sees_a_broken_page(reports, rendered):
    # the dyno report without its BokehJS: nothing can draw, and the page says why
    got = rendered["broken"]
    assert got["roots"] == reports["dyno"][1] and got["rendered"] == 0
    assert any("Bokeh" in e for e in got["errors"]), got["errors"]


def test_reports_are_one_file(reports):
    # nothing outside the page is fetched: no src/href to another file or the network
    for path, _, _ in reports.values():
        text = path.read_text()
        assert not re.search(r"""<(script|link|img)[^>]+(src|href)=["'](?!data:)""", text)


def test_cli_json_keys_unchanged(reports):
    s = json.loads((reports["dyno"][0].parent / "summary.json").read_text())
    assert set(s) == {"damper", "program", "runs", "frequency_response", "report", "wall_time_s"}


def _small_dyno(tmp_path):
    p = tmp_path / "two.toml"
    p.write_text(
        '[program]\nname = "two"\n[[runs]]\nkind = "sine"\namplitude_mm = 10.0\nfrequency_hz = 2.0\n'
        '[[runs]]\nkind = "sine"\namplitude_mm = 10.0\nfrequency_hz = 6.0\n'
    )
    return dyno.run(Damper.load("damper_a"), p, progress=False, settle_cycles=1, cycles=1)


def test_dyno_figures_drawn_beside_the_report_are_the_same_files(tmp_path):
    # invariant: the PNGs drawn in the forked process (while the report is written) are the
    # bytes dyno_figures writes in this one, and the report names exactly the figures drawn
    from damperlab.report.plot import loops

    res = _small_dyno(tmp_path)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    import multiprocessing as mp
    import os
    import threading

    with dyno._Figures(res, tmp_path / "a", "", True) as f:
        names = dict(f.names)
        forked = f._proc is not None
    if "fork" in mp.get_all_start_methods() and (os.cpu_count() or 1) > 1 and threading.active_count() == 1:
        assert forked  # the comparison below is of the two ways, not of one way with itself
    here = loops.dyno_figures(res, tmp_path / "b")
    assert set(names) == set(here) == {r.name for r in res.runs} | {"peak_curve"}
    for k, path in here.items():
        assert (tmp_path / "a" / Path(path).name).read_bytes() == Path(path).read_bytes(), k


def test_dyno_figures_failure_reaches_the_caller_with_its_reason(tmp_path, monkeypatch):
    # a failure in the process that draws the figures is raised in the caller, with its text
    from damperlab.report.plot import loops

    res = _small_dyno(tmp_path)

    def broken(*a, **k):
        raise ValueError("no ink")

    monkeypatch.setattr(loops, "dyno_figures", broken)
    with pytest.raises((RuntimeError, ValueError), match="no ink"):  # ValueError: drawn here, without fork
        with dyno._Figures(res, tmp_path, "", True):
            pass
