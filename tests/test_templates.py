# SPDX-License-Identifier: Apache-2.0
"""Network templates as plug-ins: the registry, the twin-tube interface pinned
against main, the mono-tube's renaming, and the definition schema version.

Expected values and their sources:
- the twin-tube's CSV headers and FMU variables: ``tests/data/twin_tube_interface.json``,
  recorded from main before the templates became plug-ins (its ``note`` says how);
- the quasi-static flow areas: an invariant of incompressible flow (the net flow
  into a node and the nodes behind it is the rate of change of their volume,
  the sum of the ``dV/dx`` that the template gave the core);
- the gas node's pressure at rest: the core's equilibrium (``Damper.static_pressure``).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from damperlab import Damper, DefinitionError, dyno, signals, templates
from damperlab.definition import SCHEMA_VERSION, Definition, DefinitionMigrationWarning, builtin

ROOT = Path(__file__).resolve().parents[1]
PINNED = json.loads((Path(__file__).parent / "data" / "twin_tube_interface.json").read_text())
BUILTINS = ("damper_a", "damper_b", "ttx25_generic", "monotube_generic", "ttx25", "ttx25_catalogue")


# ---------------------------------------------------------------- registry
def test_registry_lists_the_builtin_templates():
    assert {"twin_tube", "mono_tube", "ttx"} <= set(templates.names())
    tt, mt = templates.get("twin_tube"), templates.get("mono_tube")
    assert tt.nodes == ("rebound", "compression", "reservoir") and tt.gas_node == "reservoir"
    assert mt.nodes == ("rebound", "compression") and mt.gas_node == "compression"
    # the thesis's numbering K1..K4 of the twin-tube valves
    assert [(v.number, v.name) for v in tt.valves] == [
        (1, "piston_rebound"),
        (2, "piston_compression"),
        (3, "base_compression"),
        (4, "base_intake"),
    ]
    with pytest.raises(KeyError, match="no network template 'ttx9'"):
        templates.get("ttx9")


def test_register_rejects_an_inconsistent_template():
    tt = templates.get("twin_tube")
    with pytest.raises(ValueError, match="already registered"):
        templates.register(tt)
    bad = [
        dataclasses.replace(tt, name="x1", gas_node="nowhere"),
        dataclasses.replace(tt, name="x2", valves=tt.valves[1:]),
        dataclasses.replace(tt, name="x3", quasi_static=tt.quasi_static[1:]),
        dataclasses.replace(tt, name="x4", quasi_static=tt.quasi_static[:1]),
    ]
    for t, msg in zip(bad, ("gas node", "numbered 1..n", "not known yet", "unsolved")):
        with pytest.raises(ValueError, match=msg):
            templates.register(t)
        assert t.name not in templates.names()


@pytest.mark.parametrize("name", BUILTINS)
def test_quasi_static_areas_are_the_volume_rates_behind_each_node(name):
    # invariant: each step's area is the sum of dV/dx of its node and every node fed through it
    d = Damper.load(name)
    d.compile()
    tpl = d.network_template
    g = d.geometry
    children = {n: [s.node for s in tpl.quasi_static if s.known == n] for n in tpl.nodes}

    def behind(n):
        return [n] + [m for c in children[n] for m in behind(c)]

    for s in tpl.quasi_static:
        expect = sum(d.node_dVdx[n] for n in behind(s.node))
        # measured: A_rod against A_p - A_a differs by round-off (~1e-16 relative)
        assert s.area(g) == pytest.approx(expect, rel=1e-13, abs=0)
    assert list(d.node_dVdx) == list(tpl.nodes)


# ---------------------------------------------------------------- twin-tube pinned against main
@pytest.fixture(scope="module")
def damper_a():
    return Damper.load("damper_a")


def test_twin_tube_csv_headers_are_unchanged(damper_a, tmp_path):
    out = tmp_path / "sim.csv"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "damperlab.cli",
            "simulate",
            "damper_a",
            "--sine",
            "15@6",
            "--cycles",
            "1",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert out.read_text().splitlines()[0] == PINNED["simulate_csv_header"]
    run = dyno.run_sine(damper_a, dyno.program("table1")[0], settle_cycles=1, cycles=1)
    from damperlab import metrics

    fvc = dyno.fvc_from_runs([run], damper_a.gas_force(0.0))
    run.summary["fvc_vs_model"] = metrics.compare(run.x, fvc.force(run.v), run.x, run.F)
    res = dyno.DynoResult(damper_a.name, [run], fvc, wall_time_s=0.0)
    dyno.write(res, damper_a, tmp_path / "dyno", plots=False)
    assert (tmp_path / "dyno" / f"{run.name}.csv").read_text().splitlines()[0] == PINNED["dyno_csv_header"]
    assert list(run.result.to_pandas().columns) == PINNED["result_to_pandas_columns"]
    # the named attributes of the twin-tube stay, and are the pressure dict's arrays
    res_ = run.result
    assert res_.p_rebound is res_.pressure["rebound"] and res_.p_reservoir is res_.pressure["reservoir"]
    assert res_.p_gas is res_.p_reservoir and res_.p_compression is res_.pressure["compression"]


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler to build the FMU")
@pytest.mark.parametrize("ver", [2, 3])
def test_twin_tube_fmu_variables_are_unchanged(damper_a, tmp_path, ver):
    fmpy = pytest.importorskip("fmpy")
    from damperlab import fmu

    p = fmu.export(damper_a, tmp_path / f"a{ver}.fmu", fmi_version=ver)
    md = fmpy.read_model_description(str(p))
    got = [[v.name, v.valueReference, v.causality, v.variability] for v in md.modelVariables]
    assert got == PINNED["fmu_variables"][str(ver)]


# ---------------------------------------------------------------- mono-tube: the documented renaming
def test_mono_tube_result_names_its_own_chambers(tmp_path):
    d = Damper.load("monotube_generic")
    s = signals.sine(15, 3, cycles=1)
    r = d.simulate_signal(s)
    assert list(r.pressure) == ["rebound", "compression"]
    assert not hasattr(r, "p_reservoir")
    assert r.p_gas is r.p_compression
    assert list(r.pressure_columns()) == ["p_rebound_bar", "p_compression_bar"]
    # every sample of the gas node's pressure is the compression chamber's (one node)
    assert np.array_equal(r.p_gas, r.pressure["compression"])
    # at rest the gas node sits at the core's equilibrium gas pressure
    rest = d.simulate(np.array([0.0, 0.1]), np.zeros(2), np.zeros(2))
    assert rest.p_gas == pytest.approx(d.static_pressure(0.0), rel=1e-13)  # measured: 3.8e-15 relative


# ---------------------------------------------------------------- schema version
def _v1_text(name="damper_a"):
    return builtin(name).read_text().replace(f"schema_version = {SCHEMA_VERSION}\n", "")


@pytest.mark.parametrize("name", BUILTINS)
def test_builtins_are_the_current_version_and_load_silently(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d = Definition.load(builtin(name))
    assert d.get("damper.schema_version") == SCHEMA_VERSION


def test_version_1_file_is_migrated_with_a_warning_naming_it(tmp_path):
    p = tmp_path / "old.toml"
    text = _v1_text().replace('template = "twin_tube"\n', "")  # version 1 could leave the template out
    p.write_text(text)
    with pytest.warns(DefinitionMigrationWarning, match=r"old\.toml: no \[damper\] schema_version.*migrated to 2"):
        d = Definition.load(p)
    assert d.template == "twin_tube" and d.get("damper.schema_version") == SCHEMA_VERSION
    # the migrated file is the same damper: the same parameter block as the built-in
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DefinitionMigrationWarning)
        assert Damper(d).compile().to_text() == Damper.load("damper_a").compile().to_text()


@pytest.mark.parametrize(
    "version,template,match",
    [
        ("3", 'template = "twin_tube"', r"damper.schema_version.*newer damperlab"),
        ("1.5", 'template = "twin_tube"', r"damper.schema_version.*integer"),
        ('"2"', 'template = "twin_tube"', r"damper.schema_version.*integer"),
        ("0", 'template = "twin_tube"', r"damper.schema_version.*run 1\.\.2"),
        ("2", "", r"damper.template.*missing required key"),
    ],
)
def test_bad_schema_version_is_a_clean_error(tmp_path, version, template, match):
    p = tmp_path / "bad.toml"
    text = builtin("damper_a").read_text().replace(f"schema_version = {SCHEMA_VERSION}", f"schema_version = {version}")
    p.write_text(text.replace('template = "twin_tube"', template))
    with pytest.raises(DefinitionError, match=match) as e:
        Definition.load(p)
    assert "bad.toml" in str(e.value)


def test_template_aliases_number_the_templates_valves():
    d = Definition.load(builtin("monotube_generic"), ["K2=1.3", "ScaleAch1=0.5"])
    assert d.get("valves.piston_compression.area_gain") == 1.3
    assert d.get("valves.piston_rebound.channel_scale") == 0.5
    assert Definition.resolve("K3", "twin_tube") == "valves.base_compression.area_gain"


def test_override_reaches_a_table_the_file_leaves_to_its_defaults(tmp_path):
    # the mono-tube file states no [thermal]; an override creates it (shared table)
    text = builtin("monotube_generic").read_text()
    assert "[thermal]" not in text
    d = Definition.load(builtin("monotube_generic"), ["thermal.heat_capacity_J_per_K=500"])
    assert d.get("thermal.heat_capacity_J_per_K") == 500.0
