# SPDX-License-Identifier: Apache-2.0
"""A network template registered from a test, without touching the package:
"single_tube_orifice", two chambers (``upper`` above the piston, ``lower`` below
it with the gas behind a floating piston) joined by one annular orifice.

It is built, simulated and exported through the same paths as the built-in
templates.  Expected values and their sources:
- the gas force at rest: the closed form ``F = -(p - p_atm) A_rod`` with the
  polytropic gas law ``p = p0 (V_G0 / (V_G0 + A_rod x0))^n`` (the floating piston
  moves by the rod volume; incompressible oil);
- oil mass: an invariant of the core (states are masses, flows move mass);
- the loop at low frequency: the incompressible, quasi-static curve that
  ``Damper.quasi_static_force`` solves through this template's flow graph;
- the names: the template's own nodes in ``Result``, the CSV columns and the FMU.
"""

from __future__ import annotations

import shutil
import tomllib

import numpy as np
import pytest

from damperlab import Damper, DefinitionError, dyno, templates
from damperlab.definition import REQUIRED, Definition
from damperlab.model import P_ATM
from damperlab.templates import FlowStep, Geometry, Template
from damperlab.templates.common import piston_and_rebound

NAME = "single_tube_orifice"

SCHEMA = {
    "geometry": {
        "lower_chamber_length_mm": ("mm", REQUIRED, 1.0, 1000.0, "piston to floating piston at mid-stroke"),
        "gas_chamber_length_mm": ("mm", REQUIRED, 1.0, 1000.0, "floating piston to the tube end at mid-stroke"),
    },
    "orifice": {
        "clearance_mm": ("mm", REQUIRED, 0.01, 2.0, "radial clearance of the annular orifice round the piston"),
        "length_mm": ("mm", REQUIRED, 0.5, 100.0, "axial length of the orifice"),
    },
}


def _geometry(d) -> Geometry:
    """Upper chamber: the annulus above the piston; lower: bore below it plus the gas."""
    g = d.data["geometry"]
    D, Ap, Ar, Aa, Vu = piston_and_rebound(g)
    Vg = Ap * g["gas_chamber_length_mm"] * 1e-3
    Vl = Ap * g["lower_chamber_length_mm"] * 1e-3 + Vg
    half = g["stroke_mm"] * 1e-3 / 2
    return Geometry(Ap, Ar, Aa, Vu, Vl, 0.0, Vg, -half, half, 0.0, D)


def _check(defn):
    g = defn.data["geometry"]
    if g["rod_diameter_mm"] >= g["bore_diameter_mm"]:
        raise defn.error("geometry.rod_diameter_mm", g["rod_diameter_mm"], "the rod must be thinner than the bore")


def _build(P, net):
    g, o = net.g, net.definition.data["orifice"]
    net.node("upper", g.V_rebound0, -g.A_annulus)
    net.node("lower", g.V_compression0, g.A_piston, gas=True, gas_V0=g.V_gas0)
    net.gap("orifice", "upper", "lower", g.bore, o["clearance_mm"] * 1e-3, o["length_mm"] * 1e-3, -1.0)


TEMPLATE = Template(
    name=NAME,
    description="test only: two chambers and one annular orifice",
    schema=SCHEMA,
    nodes=("upper", "lower"),
    gas_node="lower",
    valves=(),
    geometry=_geometry,
    check=_check,
    build=_build,
    quasi_static=(FlowStep("upper", "lower", lambda g: -g.A_annulus),),
)

TEXT = f"""
[damper]
schema_version = 2
name = "orifice test damper"
template = "{NAME}"

[geometry]
bore_diameter_mm = 36.0
rod_diameter_mm = 14.0
stroke_mm = 100.0
rebound_chamber_length_mm = 80.0
lower_chamber_length_mm = 90.0
gas_chamber_length_mm = 60.0

[gas]
preload_bar_gauge = 20.0
polytropic_exponent = 1.2

[orifice]
clearance_mm = 0.12
length_mm = 6.0

[friction]
coulomb_N = 0.0
"""


@pytest.fixture(scope="module")
def damper(tmp_path_factory):
    templates.register(TEMPLATE)
    p = tmp_path_factory.mktemp("orifice") / "orifice.toml"
    p.write_text(TEXT)
    yield Damper.load(p)
    templates.unregister(NAME)


def test_builds_the_templates_network(damper):
    P = damper.compile()
    assert P.n_nodes == 2 and P.n_elems == 1
    assert damper.element_names == ["orifice"] and damper.node_names == ("upper", "lower")
    # its own table is validated like any other
    bad = TEXT.replace("clearance_mm = 0.12", "clearance_mm = 5.0")
    with pytest.raises(DefinitionError, match=r"orifice.clearance_mm.*above the physical range"):
        Definition(tomllib.loads(bad), file="bad.toml")


@pytest.mark.parametrize("x0_mm", [-40.0, 0.0, 40.0])
def test_force_at_rest_is_the_gas_force(damper, x0_mm):
    g = damper.geometry
    n = damper.definition.data["gas"]["polytropic_exponent"]
    p0 = damper.definition.data["gas"]["preload_bar_gauge"] * 1e5 + P_ATM
    x0 = x0_mm * 1e-3
    p = p0 * (g.V_gas0 / (g.V_gas0 + g.A_rod * x0)) ** n
    # measured: 7.6e-4 relative at -40 mm, 5.1e-4 at +40 mm (the oil's own compressibility), 1e-11 at 0
    assert damper.gas_force(x0) == pytest.approx(-(p - P_ATM) * g.A_rod, rel=2e-3)


def test_sine_conserves_oil_and_names_its_chambers(damper, tmp_path):
    r = dyno.run_sine(damper, dyno.RunSpec(0, 20, 2.0), settle_cycles=1, cycles=2, samples_per_cycle=400)
    res = r.result
    assert res.oil_mass_drift_rel <= 1e-13  # measured: 3.0e-15 (round-off)
    assert list(res.pressure) == ["upper", "lower"] and res.p_gas is res.p_lower
    assert list(res.pressure_columns()) == ["p_upper_bar", "p_lower_bar"]
    assert list(res.flow) == ["orifice"] and res.lift == {}
    # loop work equals the dissipated energy (energy balance of the core)
    assert abs(r.summary["energy_balance_rel_error"]) < 2e-4  # measured: 4.9e-5


def test_slow_loop_follows_the_quasi_static_curve(damper):
    # closed form: the incompressible, quasi-static limit through this template's flow graph
    r = dyno.run_sine(damper, dyno.RunSpec(0, 30, 0.05), settle_cycles=1, cycles=1, samples_per_cycle=400)
    idx = np.flatnonzero(np.abs(r.v) > 0.3 * np.abs(r.v).max())
    Fqs = np.array([damper.quasi_static_force([r.v[i]], x=r.x[i])[0] for i in idx])
    assert np.max(np.abs(r.F[idx] - Fqs)) < 1e-3 * np.abs(r.F).max()  # measured: 2.0e-4 of the peak


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler to build the FMU")
def test_fmu_takes_the_templates_names(damper, tmp_path):
    fmpy = pytest.importorskip("fmpy")
    from damperlab import fmu

    path = fmu.export(damper, tmp_path / "orifice.fmu", fmi_version=2)
    names = [v.name for v in fmpy.read_model_description(str(path)).modelVariables]
    assert {"p_upper", "p_lower", "flow_orifice", "m_upper_dev", "m_lower_dev"} <= set(names)
    assert not any(n.startswith("K") and n[1:].isdigit() for n in names)  # no valves, no K<i>
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(path)) == []
