# SPDX-License-Identifier: Apache-2.0
"""Batched co-simulation (``Solver.step_many``) and output selection (``simulate(outputs=...)``).

Expected numbers and their sources: the per-step path itself (``Solver.step``, the same
``dl_solver_cosim_step`` called once per step from Python) and the full-output bulk run:
a batch or a selection must reproduce them bit for bit, every sample; the bytes per sample
are the closed form 8 per float (one per node for p, one per element for lift and flow)
plus 1 for the cavitation flag.
"""

import numpy as np
import pytest

from damperlab import Damper, _core, signals


@pytest.fixture(scope="module")
def damper_b():
    return Damper.load("damper_b")


def _inputs(n=400, f=7.0, A=0.012):
    t = np.arange(n + 1) * 1e-3
    w = 2 * np.pi * f
    return t, A * np.sin(w * t), A * w * np.cos(w * t), -A * w * w * np.sin(w * t)


def test_step_many_is_the_per_step_path(damper_b):
    P = damper_b.compile(cosim=True)
    rt, at = damper_b.tolerances(cosim=True)
    t, x, v, a = _inputs()
    S1 = _core.Solver(P, t[0], x[0], v[0], rt, at * 1e5)
    S2 = _core.Solver(P, t[0], x[0], v[0], rt, at * 1e5)
    F1, p1 = [], []
    for k in range(len(t) - 1):
        F1.append(S1.step(t[k + 1], x[k], v[k], a[k], dx=(v[k],), dv=(a[k],)))
        pt = S1.point
        p1.append(list(pt.p[:3]))
    o = S2.step_many(t[1:], x[:-1], v[:-1], a[:-1], dx=v[:-1, None], dv=a[:-1, None], outputs=("F", "p", "E_diss"))
    assert np.array_equal(o["F"], np.array(F1))
    assert np.array_equal(o["p"], np.array(p1))
    assert S1.stats == S2.stats
    assert set(o) == {"F", "p", "E_diss"}
    # E_diss grows: the dissipated power of a damper is never negative
    assert np.all(np.diff(o["E_diss"]) >= 0)


def _point_fields(pt):
    return {
        name: (list(getattr(pt, name)) if name in ("p", "lift", "flow") else getattr(pt, name))
        for name, _ in pt._fields_
    }


@pytest.mark.parametrize("cosim", [True, False])
def test_light_step_ends_are_completed_on_request(damper_b, cosim):
    """Steps whose outputs keep no lift, flow or P_diss end light (the force's outputs
    only); the solver's point is then completed by the full model at the step end.

    Source: the same steps taken with every output kept (full step ends): every field
    of the point after each batch, and the forces of every step, bit for bit."""
    P = damper_b.compile(cosim=cosim)
    rt, at = damper_b.tolerances(cosim=cosim)
    t, x, v, a = _inputs()
    light = _core.Solver(P, t[0], x[0], v[0], rt, at * 1e5)
    full = _core.Solver(P, t[0], x[0], v[0], rt, at * 1e5)
    for i in range(0, 400, 100):
        sl = slice(i, i + 100)
        args = (t[i + 1 : i + 101], x[sl], v[sl], a[sl])
        kw = {"dx": v[sl, None], "dv": a[sl, None]}
        o_light = light.step_many(*args, **kw, outputs=("F", "E_diss"))
        o_full = full.step_many(*args, **kw, outputs=_core.OUTPUTS)
        assert np.array_equal(o_light["F"], o_full["F"])
        assert np.array_equal(o_light["E_diss"], o_full["E_diss"])
        pl, pf = _point_fields(light.point), _point_fields(full.point)
        assert pl == pf
        assert all(np.isfinite(pl["lift"])) and all(np.isfinite(pl["flow"])) and np.isfinite(pl["P_diss"])
    assert light.stats == full.stats


def test_step_many_in_chunks_equals_one_batch(damper_b):
    P = damper_b.compile(cosim=True)
    rt, at = damper_b.tolerances(cosim=True)
    t, x, v, a = _inputs()
    S1 = _core.Solver(P, t[0], x[0], v[0], rt, at * 1e5)
    S2 = _core.Solver(P, t[0], x[0], v[0], rt, at * 1e5)
    whole = S1.step_many(t[1:], x[:-1], v[:-1], a[:-1], dx=v[:-1, None], dv=a[:-1, None])["F"]
    parts = [
        S2.step_many(
            t[i + 1 : i + 101],
            x[i : i + 100],
            v[i : i + 100],
            a[i : i + 100],
            dx=v[i : i + 100, None],
            dv=a[i : i + 100, None],
        )["F"]
        for i in range(0, 400, 100)
    ]
    assert np.array_equal(whole, np.concatenate(parts))


def test_step_many_bad_step_names_it(damper_b):
    P = damper_b.compile(cosim=True)
    S = _core.Solver(P, 0.0, 0.0, 0.0, 1e-4, 100.0)
    with pytest.raises(_core.CoreError, match="step 2"):
        S.step_many([1e-3, 2e-3, 1.5e-3], [0.0] * 3, [0.0] * 3)


def test_outputs_selection_keeps_only_those(damper_b):
    s = signals.sine(8, 30, 2)
    full = damper_b.simulate(s.t, s.x, s.v)
    few = damper_b.simulate(s.t, s.x, s.v, outputs=("F", "E_diss"))
    assert np.array_equal(full.F, few.F) and np.array_equal(full.E_diss, few.E_diss)
    assert few.p_gas is None and few.pressure == {} and few.V_gas is None and few.lift == {}
    assert set(few.to_pandas().columns) == {"time_s", "displacement_mm", "velocity_m_s", "force_N", "E_diss_J"}
    with pytest.raises(ValueError, match="unknown output 'Q'"):
        damper_b.simulate(s.t, s.x, s.v, outputs=("Q",))


@pytest.mark.parametrize("name", ["damper_a", "monotube_generic", "ttx25"])
def test_light_step_ends_give_the_same_force_on_every_template(name):
    """Source: the same run with every output kept (full step ends), every sample bit for
    bit.  Covers each element kind of the built-in dampers (valves, gaps, check valves,
    poppets, needles): a kind that exerts a force on the rod and were skipped at a light
    step end would change F."""
    d = Damper.load(name)
    s = signals.sine(8, 10, 2)
    full = d.simulate(s.t, s.x, s.v)
    few = d.simulate(s.t, s.x, s.v, outputs=("F", "E_diss", "oil_mass", "cavitation"))
    assert np.array_equal(full.F, few.F) and np.array_equal(full.E_diss, few.E_diss)
    assert np.array_equal(full.oil_mass, few.oil_mass) and full.stats["n_steps"] == few.stats["n_steps"]


@pytest.mark.parametrize(
    "name, overrides",
    [
        ("damper_a", {}),
        ("damper_b", {}),
        ("monotube_generic", {}),
        ("ttx25", {}),
        # self-heating: the temperature state needs the dissipated power whatever is kept
        ("damper_b", {"thermal.heat_capacity_J_per_K": 50.0, "thermal.heat_transfer_W_per_K": 0.5}),
    ],
)
def test_force_alone_skips_the_dissipated_power_and_keeps_every_force(name, overrides):
    """Source: the same run with every output kept, every sample bit for bit.  A run that
    keeps neither E_diss nor P_diss forms no dissipated power in its BDF evaluations
    (dl_solver.nopower); nothing else may change: not the force, the pressures or the
    steps, and with self-heating not the temperature either."""
    d = Damper.load(name, overrides)
    s = signals.sine(8, 10, 2)
    full = d.simulate(s.t, s.x, s.v)
    for keep in (("F",), ("F", "p", "T")):
        few = d.simulate(s.t, s.x, s.v, outputs=keep)
        assert np.array_equal(full.F, few.F), keep
        assert full.stats["n_steps"] == few.stats["n_steps"] and full.stats["n_rhs"] == few.stats["n_rhs"]
        if "p" in keep:
            assert all(np.array_equal(full.pressure[n], few.pressure[n]) for n in full.pressure)
            assert np.array_equal(full.T, few.T)


def test_output_bytes_closed_form(damper_b):
    nn, ne = len(damper_b.network_template.nodes), len(damper_b.element_names)
    assert damper_b.output_bytes() == 8 * (1 + nn + 2 * ne + 7) + 1  # F, p, lift, flow, 7 scalars, the flag
    assert damper_b.output_bytes(("F",)) == 8
    assert damper_b.output_bytes(("F", "p")) == 8 * (1 + nn)
