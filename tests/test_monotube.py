# SPDX-License-Identifier: Apache-2.0
"""The mono-tube template: a second network built from data alone (no C code).

Every expected number names its source: the gas law (closed form), the invariants
(oil mass, energy), the quasi-static valve curve, and FMPy's validator.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest

from damperlab import Damper, DefinitionError, dyno
from damperlab.definition import Definition
from damperlab.model import P_ATM

MONO = Path(__file__).resolve().parents[1] / "dampers" / "monotube_generic.toml"


@pytest.fixture(scope="module")
def mono():
    return Damper.load(MONO)


def test_network_is_two_chambers(mono):
    P = mono.compile()
    assert P.n_nodes == 2 and P.n_states == 3
    assert mono.element_names == ["piston_rebound", "piston_compression", "leakage"]


@pytest.mark.parametrize("x0_mm", [-60.0, 0.0, 60.0])
def test_force_at_rest_is_gas_force(mono, x0_mm):
    # closed form: the floating piston moves by the rod volume, so the gas volume is
    # V_G0 + A_rod x0 (incompressible oil) and p = p0 (V_G0 / V_G)^n; F = -(p - p_atm) A_rod
    g = mono.geometry
    p0 = mono.definition.data["gas"]["preload_bar_gauge"] * 1e5 + P_ATM
    n = mono.definition.data["gas"]["polytropic_exponent"]
    x0 = x0_mm * 1e-3
    p = p0 * (g.V_gas0 / (g.V_gas0 + g.A_rod * x0)) ** n
    assert mono.gas_force(x0) == pytest.approx(-(p - P_ATM) * g.A_rod, rel=2e-3)


def test_invariants_over_table1(mono):
    # invariants: oil mass conserved, loop work equals dissipated energy within 1 %
    res = dyno.run(mono, progress=False)
    # measured: drift 0.03 eps * steps (1.1e-14 at worst), energy error 4.0e-4 at worst
    for r in res.runs:
        assert r.summary["oil_mass_drift_rel"] <= np.finfo(float).eps * r.result.stats["n_steps"], r.name
        assert abs(r.summary["energy_balance_rel_error"]) < 1e-3, r.name
    # the high and low positions differ through the gas volume (a stiffer gas spring low)
    runs = {r.spec.number: r for r in res.runs}
    assert runs[15].summary["gas_force_N"] > runs[16].summary["gas_force_N"]


def test_low_frequency_loop_collapses_to_quasi_static_curve(mono):
    # closed form: the incompressible, quasi-static valve curve (Damper.quasi_static_force)
    # at every sample away from the reversals; rtol 1e-5 keeps the integrator's error out
    # (default tolerances: 0.125 % of max |F|; rtol 1e-5: 0.021 %, rtol 1e-7: 0.019 %, measured)
    r = dyno.run_sine(
        mono, dyno.RunSpec(0, 45, 0.05), settle_cycles=1, cycles=1, samples_per_cycle=400, rtol=1e-5, atol_bar=1e-4
    )
    idx = np.flatnonzero(np.abs(r.v) > 0.3 * np.abs(r.v).max())
    Fqs = np.array([mono.quasi_static_force([r.v[i]], x=r.x[i])[0] for i in idx])
    assert np.max(np.abs(r.F[idx] - Fqs)) < 0.0003 * np.abs(r.F).max()  # measured 0.00021


def test_template_has_its_own_valves_and_geometry(tmp_path):
    text = MONO.read_text()
    p = tmp_path / "m.toml"
    p.write_text(text + "\n[valves.base_compression]\nchannel_area_mm2 = 5.0\n")
    with pytest.raises(DefinitionError, match=r"valves.base_compression.*unknown valve for the mono_tube template"):
        Definition.load(p)
    p.write_text(text.replace("gas_chamber_length_mm = 60.0", "gas_chamber_length_mm = 5.0"))
    with pytest.raises(DefinitionError, match=r"gas_chamber_length_mm.*squeezed"):
        Definition.load(p)
    p.write_text(text.replace('template = "mono_tube"', 'template = "mono_tub"'))
    with pytest.raises(DefinitionError, match=r"did you mean 'mono_tube'"):
        Definition.load(p)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler to build the FMU")
def test_mono_tube_exports_a_valid_fmu(mono, tmp_path):
    fmpy = pytest.importorskip("fmpy.validation")
    from damperlab import fmu

    path = fmu.export(mono, tmp_path / "mono.fmu", fmi_version=2)
    assert fmpy.validate_fmu(str(path)) == []  # FMPy's validator: no problems
