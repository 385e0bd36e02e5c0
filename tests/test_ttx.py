# SPDX-License-Identifier: Apache-2.0
"""The TTX template (solid piston, head valves) and its adjusters.

Every expected number names its source: the gas law (closed form), the invariants
(oil mass, energy), the quasi-static valve curve, the adjuster counting rule, and
the manufacturer's chart (read from the shared folder at run time).
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from _paths import shared_file
from damperlab import Damper, DefinitionError, compare, dyno, templates
from damperlab.definition import Definition
from damperlab.io.measured import per_cycle
from damperlab.model import P_ATM

ROOT = Path(__file__).resolve().parents[1]
UNIT = ROOT / "dampers" / "ttx25.toml"
CATALOGUE = ROOT / "dampers" / "ttx25_catalogue.toml"


@pytest.fixture(scope="module")
def ttx():
    return Damper.load(UNIT)


def test_network_nodes_and_valve_numbers(ttx):
    t = templates.get("ttx")
    assert t.nodes == ("rebound", "compression", "junction", "mid_compression", "mid_rebound")
    assert [v.number for v in t.valves] == list(range(1, 9))
    P = ttx.compile()
    assert P.n_nodes == 5
    assert ttx.element_names == [
        "shim_c",
        "shim_r",
        "needle_c",
        "needle_r",
        "poppet_c",
        "poppet_r",
        "check_c",
        "check_r",
        "leakage",
    ]
    # K1/K2 are the two shim stacks, the only valves with an area gain
    d = Damper.load(UNIT, {"K1": 1.5})
    assert d.definition.data["valves"]["shim_c"]["area_gain"] == 1.5


@pytest.mark.parametrize("x0_mm", [-20.0, 0.0, 20.0])
def test_force_at_rest_is_gas_force(ttx, x0_mm):
    # closed form: the separating piston takes the rod volume, so the gas shrinks as the rod
    # enters (x0 < 0): V = V_gas0 + A_rod x0; p = p0 (V_gas0 / V)^n;
    # F = -(p - p_atm) A_rod (thermal expansion and oil compressibility: below 2e-3)
    g = ttx.geometry
    p0 = ttx.definition.data["gas"]["preload_bar_gauge"] * 1e5 + P_ATM
    n = ttx.definition.data["gas"]["polytropic_exponent"]
    x0 = x0_mm * 1e-3
    p = p0 * (g.V_gas0 / (g.V_gas0 + g.A_rod * x0)) ** n
    assert ttx.gas_force(x0) == pytest.approx(-(p - P_ATM) * g.A_rod, rel=2e-3)


def test_clicks_counted_from_open_mirror_the_clicks_from_closed():
    # counting rule: from open, clicks c leave total - c positions open; from closed, c open.
    # So LS c counted from open and LS 25 - c counted from closed are one damper.  (The unit
    # counts from open, the chart from closed; since the unit's valve laws were refitted on
    # its dyno runs, the two files no longer share the mechanics, so the rule is checked on one.)
    assert Definition.load(UNIT).data["adjusters"]["ls_clicks_from"] == "open"
    assert Definition.load(CATALOGUE).data["adjusters"]["ls_clicks_from"] == "closed"
    v = np.array([-0.25, -0.05, 0.05, 0.25])
    for c in (0, 7, 18, 25):
        a = Damper.load(
            CATALOGUE, {"adjusters.ls_clicks_from": "open", "adjusters.lsc_clicks": c, "adjusters.lsr_clicks": c}
        )
        b = Damper.load(CATALOGUE, {"adjusters.lsc_clicks": 25 - c, "adjusters.lsr_clicks": 25 - c})
        assert a.quasi_static_force(v, friction=False) == pytest.approx(
            b.quasi_static_force(v, friction=False), rel=1e-9
        )


def test_adjusters_move_the_force_the_right_way(ttx):
    # the laws: more needle positions open = softer at low speed; more HS turns = stiffer
    v = np.array([-0.05, 0.05])
    base = np.abs(
        Damper.load(CATALOGUE, {"adjusters.lsc_clicks": 5, "adjusters.lsr_clicks": 5}).quasi_static_force(
            v, friction=False
        )
    )
    more_open = np.abs(
        Damper.load(CATALOGUE, {"adjusters.lsc_clicks": 15, "adjusters.lsr_clicks": 15}).quasi_static_force(
            v, friction=False
        )
    )
    assert np.all(more_open < base)
    vh = np.array([-0.25, 0.25])
    soft = np.abs(
        Damper.load(CATALOGUE, {"adjusters.hsc_turns": 0, "adjusters.hsr_turns": 0}).quasi_static_force(
            vh, friction=False
        )
    )
    hard = np.abs(
        Damper.load(CATALOGUE, {"adjusters.hsc_turns": 4, "adjusters.hsr_turns": 4}).quasi_static_force(
            vh, friction=False
        )
    )
    assert np.all(hard > soft)


@pytest.mark.parametrize(
    "file,ov",
    [
        (UNIT, {"friction.coulomb_N_per_bar": 0.0}),
        (ROOT / "dampers" / "damper_a.toml", {}),
        (ROOT / "dampers" / "monotube_generic.toml", {}),
    ],
)
def test_quasi_static_without_friction_drops_the_sliding_friction(file, ov):
    # closed form: in the sliding state z = sign(v) F_c / k the seal force is k z = sign(v) F_c
    # (+ c_v v); friction=False leaves exactly that out
    d = Damper.load(file, ov)
    fr = d.definition.data["friction"]
    v = np.array([-0.3, -0.02, 0.02, 0.3])
    diff = d.quasi_static_force(v) - d.quasi_static_force(v, friction=False)
    assert diff == pytest.approx(np.sign(v) * fr["coulomb_N"] + fr["viscous_Ns_per_m"] * v, abs=1e-9)


def test_quasi_static_friction_grows_with_the_rebound_pressure(ttx):
    # the law: F_c = F_c0 + coulomb_N_per_bar (p_R - p_atm) at the rebound chamber's pressure,
    # which is the gas pressure plus the rebound valve's drop in rebound (v > 0)
    fr = ttx.definition.data["friction"]
    v = np.array([-0.1, 0.1])
    diff = ttx.quasi_static_force(v) - ttx.quasi_static_force(v, friction=False)
    p_gauge_bar = ttx.definition.data["gas"]["preload_bar_gauge"]
    assert abs(diff[0]) > fr["coulomb_N"] + fr["coulomb_N_per_bar"] * 0.9 * p_gauge_bar
    assert diff[1] > abs(diff[0])  # rebound raises p_R above the gas pressure


def test_invariants_over_a_cycle(ttx):
    # invariants: oil mass conserved, loop work equals dissipated energy
    # (15 mm at 1.5 Hz, 0.14 m/s, at rtol 1e-5: measured energy error -4.0e-5 with RODAS4; at the
    # file's rtol 1e-4 it is 7.8e-4, the integrator's tolerance, not the model)
    r = dyno.run_sine(
        ttx, dyno.RunSpec(0, 15, 1.5), settle_cycles=1, cycles=1, samples_per_cycle=400, rtol=1e-5, atol_bar=1e-4
    )
    assert r.summary["oil_mass_drift_rel"] <= np.finfo(float).eps * r.result.stats["n_steps"]
    assert abs(r.summary["energy_balance_rel_error"]) < 5e-4


def test_low_frequency_loop_collapses_to_quasi_static_curve(ttx):
    # closed form: the incompressible, quasi-static curve (friction=False) against the simulated
    # force less its seal friction, at every sample away from the reversals (the seal's presliding
    # spans about 3 mm here, so the friction itself is compared nowhere); measured 0.072 % of max |F|
    r = dyno.run_sine(
        ttx, dyno.RunSpec(0, 15, 0.05), settle_cycles=1, cycles=1, samples_per_cycle=400, rtol=1e-5, atol_bar=1e-4
    )
    Fh = r.F - r.result.F_friction[r.rec]
    idx = np.flatnonzero(np.abs(r.v) > 0.3 * np.abs(r.v).max())
    Fqs = np.array([ttx.quasi_static_force([r.v[i]], x=r.x[i], friction=False)[0] for i in idx])
    assert np.max(np.abs(Fh[idx] - Fqs)) < 0.002 * np.abs(Fh).max()


@pytest.mark.parametrize("turns", [0, 1, 2, 3, 4])
def test_poppet_opening_starts_at_or_above_zero_pressure(turns):
    # The smoothed opening spans F_0/A_s -+ ramp; the template caps the ramp at the cracking
    # pressure F_0/A_s (closed form), so the lift starts at dp >= 0 at every HS position and a
    # one-way poppet passes nothing backwards.  At 0 turns the rebound poppet's preload
    # (2.16 N over 50.3 mm^2: 0.43 bar) is below the file's ramp_bar (0.51 bar), so the cap acts.
    import math

    from damperlab.templates.ttx import poppet_ramp_Pa, poppet_spring

    d = Definition.load(UNIT, {"adjusters.hsc_turns": turns, "adjusters.hsr_turns": turns})
    for name in ("poppet_c", "poppet_r"):
        v = d.data["valves"][name]
        F0, _ = poppet_spring(v, turns)
        A_s = math.pi / 4 * (v["seat_diameter_mm"] * 1e-3) ** 2
        ramp = poppet_ramp_Pa(v, F0)
        assert ramp == min(v["ramp_bar"] * 1e5, F0 / A_s)
        assert F0 / A_s - ramp >= 0.0
    if turns == 0:
        v = d.data["valves"]["poppet_r"]
        assert poppet_ramp_Pa(v, poppet_spring(v, 0)[0]) < v["ramp_bar"] * 1e5
    # and the damper at this setting builds and runs (without the cap, 0 turns would be refused)
    Damper(d).quasi_static_force([-0.5, 0.5])


def _write(tmp_path, text):
    p = tmp_path / "t.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "old,new,match",
    [
        ('ls_clicks_from = "open"', 'ls_clicks_from = "half"', r"adjusters.ls_clicks_from.*\"closed\" or \"open\""),
        ("lsc_clicks = 18.0", "lsc_clicks = 30.0", r"adjusters.lsc_clicks.*ls_clicks_total"),
        ("hsr_turns = 1.0", "hsr_turns = 5.0", r"adjusters.hsr_turns.*hs_turns_max"),
        ("volume_cm3 = 15.0", "volume_cm3 = 1.0", r"gas.volume_cm3.*squeezed out"),
        (
            "compression_chamber_length_mm = 45.0",
            "compression_chamber_length_mm = 10.0",
            r"compression_chamber_length_mm.*negative volume",
        ),
        ("od_mm = 17.0", "od_mm = 15.0", r"valves.shim_c.stack.shims\[0\].od_mm.*inside"),
        ("seat_diameter_mm = 8.0", "seat_diameter_mm = 30.0", r"valves.poppet_c.seat_diameter_mm.*bore"),
    ],
)
def test_bad_definitions_are_clean_errors(tmp_path, old, new, match):
    text = UNIT.read_text(encoding="utf-8")
    assert old in text
    with pytest.raises(DefinitionError, match=match):
        Definition.load(_write(tmp_path, text.replace(old, new, 1)))


def test_adjuster_overrides_as_key_value_strings():
    # the CLI's --set KEY=VALUE form and the dict form give the same definition
    a = Definition.load(UNIT, ["adjusters.lsc_clicks=12"])
    b = Definition.load(UNIT, {"adjusters.lsc_clicks": 12})
    assert a.data["adjusters"]["lsc_clicks"] == b.data["adjusters"]["lsc_clicks"] == 12


def _bench():
    spec = importlib.util.spec_from_file_location("bench_ttx_chart", ROOT / "benchmarks" / "bench_ttx_chart.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


@pytest.mark.skipif(
    shared_file(*("data", "dyno", "ohlins_ttx25", "manufacturer", "ohlins_digitized_curves_long.csv")) is None,
    reason="needs the manufacturer's chart in the shared folder",
)
def test_catalogue_reproduces_the_manufacturer_chart():
    # the manufacturer's chart (22 curves): every curve within 10 % of its largest force
    # (RMS over v >= 1 in/s); measured worst 9.0 % (rebound HS4 LS25)
    b = _bench()
    curves = b.read_chart(shared_file(*b.CHART))
    assert len(curves) == 22
    errs = b.curve_errors(CATALOGUE, curves)
    assert max(errs.values()) <= b.TARGET_ALL, {k: round(v, 3) for k, v in errs.items() if v > b.TARGET_ALL}


# ---------------------------------------------------------------- against the dyno runs
PSI_BAR = 6894.757e-5
#: The force channel's delay on this dyno, fitted with the file's values as a nuisance
#: parameter of the rig (benchmarks/bench_ttx_dyno.py prints it; it is not in the file).
#: With it the model's reversal band is 28.3 / 35.3 N against the data's 24.8 / 34.8 N (the file
#: refitted with RODAS4 at rtol 1e-5; at rtol 1e-4 it read 28.7 / 36.9 N through 12.4 ms).
DYNO_DELAY_S = 14.19e-3


def _run(name):
    import warnings

    from _paths import ttx_run
    from damperlab.io.measured import read_measurement

    path = ttx_run(name)
    if path is None:
        pytest.skip("needs the TTX25 dyno runs in the shared folder")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_measurement(path)


def _unit(psi, hs, ls):
    """The unit at a run's gas preload (psi gauge) and adjuster setting (the same HS and LS both ways)."""
    return Damper.load(
        UNIT,
        {
            "gas.preload_bar_gauge": psi * PSI_BAR,
            "adjusters.hsc_turns": hs,
            "adjusters.hsr_turns": hs,
            "adjusters.lsc_clicks": ls,
            "adjusters.lsr_clicks": ls,
        },
    )


def _drive(name, psi, hs, ls):
    """The unit at a run's setting driven by the run's own displacement (centred, smoothed by the velocity's filter)."""
    m = _run(name)
    d = _unit(psi, hs, ls)
    return m, d, d.simulate(m.t, compare.model_input(m), m.v)


def reversal_band(x, F):
    """Half the difference of the forces at the largest and the smallest x of each whole cycle
    (cycles between upward crossings of the stroke's middle), averaged over the cycles (N)."""
    s = x - 0.5 * (x.max() + x.min())
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    halves = [
        0.5 * (F[a : b + 1][np.argmax(x[a : b + 1])] - F[a : b + 1][np.argmin(x[a : b + 1])])
        for a, b in zip(up[:-1], up[1:])
    ]
    return float(np.mean(halves))


def _bands(name, psi):
    """The reversal band of the unit at HS 1/1 LS 18/18 driven by the run (the model's force
    read through the force channel's delay, as the dyno records it) and of the run itself (N)."""
    m, d, r = _drive(name, psi, 1, 18)
    model = reversal_band(m.x - m.meta["x_mid_m"], np.interp(m.t - DYNO_DELAY_S, m.t, r.F))
    data = reversal_band(m.x, m.F)
    print(f"reversal band: model {model:.1f} N, data {data:.1f} N")
    return model, data


@pytest.mark.parametrize(
    "name,psi,target", [("t1_1_1_18_18_s5_n10_50psi.csv", 50, 27.0), ("t1_1_1_18_18_s5_n10_150psi.csv", 150, 35.0)]
)
def test_friction_band_at_the_reversals(name, psi, target):
    # the dyno's reversal band as quoted for these runs: about +-27 / +-35 N, within 3 N.
    # The force jumps by the band within milliseconds of a reversal, so the estimator sees the
    # force channel's delay: the model's force is compared as the dyno records it, delayed by
    # DYNO_DELAY_S (about 1 N of band per ms of delay).  Measured: 28.3 / 35.3 N
    model, _ = _bands(name, psi)
    assert model == pytest.approx(target, abs=3.0)


BAND_50PSI_XFAIL = pytest.mark.xfail(
    strict=True,
    reason="refitted with the adiabatic gas charge, the fitted delay is 14.2 ms and the model's band at 50 psi "
    "reads 28.3 N against this estimator's 24.8 N on the data (3.5 N; with the isothermal charge 28.0 N "
    "through 14.6 ms): docs/calibration.md",
)


@pytest.mark.parametrize(
    "name,psi",
    [
        pytest.param("t1_1_1_18_18_s5_n10_50psi.csv", 50, marks=BAND_50PSI_XFAIL),
        ("t1_1_1_18_18_s5_n10_150psi.csv", 150),
    ],
)
def test_friction_band_matches_the_data_estimate(name, psi):
    # the same estimator on the run itself: 24.8 / 34.8 N; within 3 N
    model, data = _bands(name, psi)
    assert model == pytest.approx(data, abs=3.0)


@pytest.mark.parametrize(
    "name,psi,hs,ls",
    [
        ("t1_1_1_18_18_s5_n10_50psi.csv", 50, 1, 18),
        ("t1_1_1_18_18_s5_n10_150psi.csv", 150, 1, 18),
        ("t1_2_2_24_24_s5_n10_100psi.csv", 100, 2, 24),
        ("t1_3_3_18_18_s5_n100_50psi.csv", 50, 3, 18),
        ("t1_3_3_24_24_s5_n10_100psi.csv", 100, 3, 24),
    ],
)
def test_positive_pressure_balance_on_the_dyno_runs(name, psi, hs, ls):
    # the design rule of a gas-charged head-valve damper (positive pressure balance): each
    # chamber is fed from the gas side through a nearly lossless check, so no chamber falls
    # below 0.95 of the absolute gas pressure at the same instant, and nothing cavitates
    # (measured lowest ratio: 0.979 at 50 psi, 0.991 at 150 psi, 0.988 at 100 psi)
    _, d, r = _drive(name, psi, hs, ls)
    ratio = np.minimum(r.pressure["rebound"], r.pressure["compression"]) / r.p_gas
    assert ratio.min() >= 0.95, ratio.min()
    assert not r.cavitation.any()


_LS18 = (("t1_1_1_18_18_s5_n10_50psi.csv", 1), ("t1_3_3_18_18_s5_n100_50psi.csv", 3), 50, 18)
_LS24 = (("t1_2_2_24_24_s5_n10_100psi.csv", 2), ("t1_3_3_24_24_s5_n10_100psi.csv", 3), 100, 24)


def cycle_peak(m, F, direction):
    """The run's peak force in ``direction``: the median over its whole cycles of each cycle's
    extreme (N), as a dyno program reports it.  The run's single extreme is not used: over the
    100 cycles of the HS 3/3 LS 18 run it is a noise statistic (the model's cycle maxima
    spread over 139.2-145.8 N there, from the displacement sensor's tone in its drive, against
    114.5-115.7 N over the 10 cycles of the HS 1/1 run it is compared with)."""
    return float(np.median(_cycle_extremes(m, F, np.min if direction == "compression" else np.max)))


def _cycle_extremes(m, F, peak):
    """``peak`` (np.max or np.min) of ``F`` over each whole cycle of run ``m`` (N)."""
    return per_cycle(F, compare.measured_cycles(m), peak)


@pytest.mark.parametrize(
    "a,b,psi,ls,direction",
    [
        (*_LS18, "compression"),
        (*_LS24, "compression"),
        (*_LS18, "rebound"),
        (*_LS24, "rebound"),
    ],
)
def test_hs_turns_change_the_peak_force_as_measured(a, b, psi, ls, direction):
    # measured changes in each peak (median over the cycles of each cycle's extreme): HS 1 -> 3
    # at LS 18, 50 psi: compression -115.3 N, rebound +23.0 N; HS 2 -> 3 at LS 24, 100 psi:
    # compression -173.6 N, rebound +143.4 N.  Target: within 20 % of the data.  With the file's
    # laws, every poppet law refitted on these six runs (a fit check, not a prediction):
    # compression -124.2 N (+8 %) and -176.2 N (+2 %), rebound +27.0 N (+17 %) and +144.0 N
    # (0 %).  The runs' single extremes read -133.4 / -117.3 N (+14 %), -177.9 / -173.8 N,
    # +30.1 / +24.7 N (+22 %) and +144.1 / +143.8 N.  The model runs at the file's 25 degC; the
    # 100-cycle run warms from 26 to 28.4 degC and its rebound peak falls from 160 to 157 N
    # over it, which the median takes in (the extreme takes its cold start) and the model does not.
    (ma, _, ra), (mb, _, rb) = _drive(a[0], psi, a[1], ls), _drive(b[0], psi, b[1], ls)
    d_model = cycle_peak(mb, rb.F, direction) - cycle_peak(ma, ra.F, direction)
    d_data = cycle_peak(mb, mb.F, direction) - cycle_peak(ma, ma.F, direction)
    print(f"LS {ls}: {direction} peak change model {d_model:.1f} N, data {d_data:.1f} N")
    assert d_model == pytest.approx(d_data, rel=0.2)


def _temperature_slopes(m, F):
    """Least-squares slopes (N/K) of each whole cycle's maximum and minimum force against the
    cycle's mean temperature, with their standard errors (``scipy.stats.linregress``)."""
    from scipy.stats import linregress

    Tc = _cycle_extremes(m, m.temperature, np.mean)
    return [
        (float(f.slope), float(f.stderr)) for f in (linregress(Tc, _cycle_extremes(m, F, p)) for p in (np.max, np.min))
    ]


def test_the_warming_run_fades_per_kelvin_as_measured():
    # The 100-cycle run (HS 3/3, LS 18/18, 50 psi) warms from 26.1 to 28.5 degC on the body
    # sensor.  Measured on the data: its cycles' maxima fall by 1.042 +- 0.033 N/K and its minima
    # rise by 0.907 +- 0.056 N/K.  The file's oil slope is fitted to this run
    # (benchmarks/bench_ttx_warm.py), so this is a fit check: model minus data, measured
    # -0.064 +- 0.184 and -0.213 +- 0.413 N/K (the SE holds the drive's cycle-to-cycle noise).
    # The slope was fitted before the valve laws were refitted over the adiabatic gas charge;
    # refitted now it would read 10.92 instead of 10.66 cSt at 100 degC, within its interval.
    # With the representative oil of viscosity index 100 (15.0 / 3.7 cSt) it read -1.135 and
    # +0.694 N/K, which the 0.45 N/K bound refuses in both directions.
    m = _run("t1_3_3_18_18_s5_n100_50psi.csv")
    d, follow, _ = compare.temperature_drive(_unit(50, 3, 18), m)
    assert follow
    F, _ = compare.drive(d, m, temperature=True)
    (dr, _), (dc, _) = _temperature_slopes(m, m.F)
    assert dr == pytest.approx(-1.042, abs=0.001) and dc == pytest.approx(0.907, abs=0.001)  # the data, as read
    (mr, _), (mc, _) = _temperature_slopes(m, F)
    print(f"slopes model {mr:+.3f} / {mc:+.3f} N/K, data {dr:+.3f} / {dc:+.3f} N/K")
    assert abs(mr - dr) < 0.45 and abs(mc - dc) < 0.45


def test_dyno_program_fits_the_stroke_and_keeps_a_positive_pressure_balance(ttx):
    # the 57 mm stroke takes table 1 only shortened: runs 10-12 (45 mm) at 23.5 mm, runs 15/16
    # (30 mm high/low) skipped, each said in a warning.  Over the runs that are left, no chamber
    # falls below 0.95 of the gas pressure at the same instant and nothing cavitates
    # (measured lowest ratio 0.968, at 1.6 m/s; oil mass as in the other templates' table-1 tests)
    with pytest.warns(UserWarning) as w:
        res = dyno.run(ttx, progress=False, settle_cycles=1, cycles=1)
    said = " ".join(str(x.message) for x in w)
    assert [r.spec.number for r in res.runs] == list(range(1, 15))
    assert all(f"run{n}_45mm@" in said and "shortened to 23.5 mm" in said for n in (10, 11, 12))
    assert "run15_30mm@6Hz_high: skipped" in said and "run16_30mm@6Hz_low: skipped" in said
    for r in res.runs:
        rr = r.result
        ratio = np.minimum(rr.pressure["rebound"], rr.pressure["compression"]) / rr.p_gas
        assert ratio.min() >= 0.95, (r.name, ratio.min())
        assert not r.summary["cavitation"], r.name
        assert r.summary["oil_mass_drift_rel"] <= np.finfo(float).eps * rr.stats["n_steps"], r.name


@pytest.mark.skipif(__import__("shutil").which("cc") is None, reason="no C compiler to build the FMU")
def test_fmu_has_the_adjusters_built_in(ttx, tmp_path):
    # FMPy's validator: no problems; the adjusters set design-time areas and preloads (like
    # geometry), so the FMU exports no parameter for them: a change is a new export
    fmpy = pytest.importorskip("fmpy.validation")
    import re
    import zipfile

    from damperlab import fmu

    path = fmu.export(ttx, tmp_path / "ttx.fmu", fmi_version=2)
    assert fmpy.validate_fmu(str(path)) == []
    md = zipfile.ZipFile(path).read("modelDescription.xml").decode()
    names = re.findall(r'<ScalarVariable[^>]*name="([^"]+)"', md)
    assert "p_junction" in names and "lift_poppet_c" in names
    assert not [n for n in names if "click" in n or "turn" in n]
