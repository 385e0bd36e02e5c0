# SPDX-License-Identifier: Apache-2.0
"""Shim stacks: bounds from physics, identical shims solved as one pack, and stiffer never lifts more."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from damperlab import Damper, shimstack
from damperlab.errors import DefinitionError

DP = np.linspace(0.1, 100.0, 60) * 1e5


def stack(shims, **kw):
    t = {
        "clamp_diameter_mm": 8.0,
        "seat_diameter_mm": 20.0,
        "young_modulus_GPa": 206.0,
        "poisson_ratio": 0.3,
        "shims": shims,
    }
    t.update(kw)
    return shimstack.parse_stack(t, file="s.toml")


SPRING = {"rate_N_per_mm": 20.0, "preload_N": 30.0, "diameter_mm": 12.0}


@pytest.mark.parametrize("n", [2, 3, 4, 5])
@pytest.mark.parametrize("spring", [False, True])
def test_pack_of_n_bends_as_one_plate_of_rigidity_nD(n, spring):
    """N identical shims == one shim of thickness t n^(1/3) (D ~ t^3, so rigidity n D).

    The reference is the same solver on a stack with no identical neighbours,
    so nothing is packed there.  Measured: max relative lift difference
    5.3e-11 (n = 5); before packing, the shim-by-shim solution differed from it
    by 6.1e-7 with a spring (its per-shim contacts), 7e-11 without.
    """
    kw = {"spring": SPRING} if spring else {}
    packed = stack(
        [
            {"od_mm": 22.0, "thickness_mm": 0.15},
            {"od_mm": 22.0, "thickness_mm": 0.2, "count": n},
            {"od_mm": 16.0, "thickness_mm": 0.15, "count": 2},
        ],
        **kw,
    )
    single = stack(
        [
            {"od_mm": 22.0, "thickness_mm": 0.15},
            {"od_mm": 22.0, "thickness_mm": 0.2 * n ** (1 / 3)},
            {"od_mm": 16.0, "thickness_mm": 0.15 * 2 ** (1 / 3)},
        ],
        **kw,
    )
    a = shimstack.lift_table(packed).lift(DP)
    b = shimstack.lift_table(single).lift(DP)
    assert np.max(np.abs(a - b)) <= 4e-10 * np.max(b)


def test_pack_cost_does_not_grow_with_count():
    """Identical shims share one plate's degrees of freedom: 100 shims, one plate's DOFs."""
    one = shimstack.plate_model(stack([{"od_mm": 22.0, "thickness_mm": 0.1}]))
    many = shimstack.plate_model(stack([{"od_mm": 22.0, "thickness_mm": 0.1, "count": 100}]))
    assert many.ndof == one.ndof and many.G.shape == one.G.shape
    assert len(many.n_nodes) == 100  # per-shim outputs stay per shim


def test_pack_stress_is_per_shim():
    """Each shim of a pack bends at the pack's curvature: sigma = E t / (2 (1 - nu^2)) kappa, its own t."""
    n = 3
    s = stack([{"od_mm": 22.0, "thickness_mm": 0.2, "count": n}])
    sig = shimstack.bending_stresses(s, 20e5)
    assert len(sig) == n
    for _r, sr, _st in sig[1:]:
        np.testing.assert_array_equal(sr, sig[0][1])


@pytest.mark.parametrize("thickness,ok", [(0.2, True), (50.0, False), (1e6, False)])
def test_thickness_against_the_free_span(thickness, ok):
    """Free span (22 - 8) / 2 = 7 mm: above 3.5 mm a shim is a block, refused."""
    sh = [{"od_mm": 22.0, "thickness_mm": thickness}]
    if ok:
        assert stack(sh).warnings == ()
    else:
        with pytest.raises(DefinitionError, match=r"shims\[0\].thickness_mm.*half its free span"):
            stack(sh)


def test_thick_shim_warns():
    s = stack([{"od_mm": 22.0, "thickness_mm": 1.0}])  # 1 mm > 0.7 mm = span / 10
    assert len(s.warnings) == 1 and "tenth of its free span" in s.warnings[0]


@pytest.mark.parametrize(
    "key,value,match",
    [
        ("od", 3e13, r"od_mm.*above the physical bound 200"),
        ("count", 101, r"count.*more than 100"),
        ("count", 10**12, r"count.*more than 100"),
        ("preload_N", 3e13, r"spring.preload_N.*above"),
        ("rate", 1e9, r"spring.rate_N_per_mm.*above"),
        ("young", 1e6, r"young_modulus_GPa.*above"),
        ("max_lift", 50.0, r"max_lift_mm.*above"),
        ("huge_int", 10**400, r"od_mm.*too large"),
    ],
)
def test_stack_values_have_upper_bounds(key, value, match):
    sh = {"od_mm": 22.0, "thickness_mm": 0.2}
    kw = {}
    if key == "od":
        sh["od_mm"] = value
        kw["seat_diameter_mm"] = 20.0
    elif key == "count":
        sh["count"] = value
    elif key == "preload_N":
        kw["spring"] = dict(SPRING, preload_N=value)
    elif key == "rate":
        kw["spring"] = dict(SPRING, rate_N_per_mm=value)
    elif key == "young":
        kw["young_modulus_GPa"] = value
    elif key == "max_lift":
        kw["max_lift_mm"] = value
    elif key == "huge_int":
        sh["od_mm"] = value
    with pytest.raises(DefinitionError, match=match):
        stack([sh], **kw)


def test_od_within_the_bore_in_a_definition():
    with pytest.raises(DefinitionError, match=r"shims\[0\].od_mm.*bore"):
        Damper.load("damper_a", ["valves.piston_rebound.stack.shims[0].od_mm=31"]).compile()


# ---------------------------------------------------------------- stiffer never lifts more
_shim = st.fixed_dictionaries(
    {"od_mm": st.floats(12.0, 28.0), "thickness_mm": st.floats(0.08, 0.4), "count": st.integers(1, 4)}
)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    shims=st.lists(_shim, min_size=1, max_size=3), which=st.integers(0, 2), dt=st.floats(0.01, 0.2), extra=st.booleans()
)
def test_stiffer_never_lifts_more(shims, which, dt, extra):
    """A thicker shim, or one more shim, never raises the lift at any dp (monotone plate stiffness)."""
    shims = sorted(shims, key=lambda s: -s["od_mm"])  # from the seat outward, tapering
    shims[0]["od_mm"] = max(shims[0]["od_mm"], 20.5)  # the first shim reaches the seat
    base = stack(shims)
    stiff = [dict(s) for s in shims]
    i = which % len(stiff)
    if extra:
        stiff[i]["count"] += 1
    else:
        stiff[i]["thickness_mm"] += dt
    y0 = shimstack.lift_table(base).lift(DP)
    y1 = shimstack.lift_table(stack(stiff)).lift(DP)
    # 1e-12 m: a thousandth of a nanometre, far below any real difference, above round-off of mm lifts
    assert np.all(y1 <= y0 + 1e-12 * max(1.0, float(np.max(y0))))
