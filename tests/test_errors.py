# SPDX-License-Identifier: Apache-2.0
"""Bad input gets one line naming the file and key, the row and column, or the flag; exit code 2.

Each case here is a finding of a hostile-input campaign: before the fix it gave
a traceback, a message without the file or flag, a hang or silently accepted
nonsense.
"""

import os

import numpy as np
import pytest

from damperlab import Damper, cli
from damperlab.definition import Definition, builtin
from damperlab.errors import DefinitionError, MeasurementError
from damperlab.io.measured import read_measurement

DAMPER_A = builtin("damper_a")
FAST = ["--sine", "5@1", "--cycles", "1", "--settle-cycles", "1", "--samples-per-cycle", "40"]


def run_cli(capsys, *argv):
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:  # argparse: a bad flag value
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def rc_err(capsys, *argv):
    rc, _, err = run_cli(capsys, *argv)
    return rc, err


def assert_clean(rc, err, *words):
    """Exit 2, one line ``damperlab ...: error: ...`` naming every word, no traceback."""
    assert rc == 2, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert "error:" in last and last.startswith("damperlab"), last
    for w in words:
        assert w in last, (w, last)


def mutated(tmp_path, old, new, name="d.toml", text=None):
    text = DAMPER_A.read_text() if text is None else text
    assert old in text
    p = tmp_path / name
    p.write_text(text.replace(old, new, 1))
    return p


# ---------------------------------------------------------------- definitions
def test_template_as_a_list_names_the_key(capsys, tmp_path):
    p = mutated(tmp_path, 'template = "twin_tube"', "template = [1, 2]")
    assert_clean(*rc_err(capsys, "simulate", str(p), *FAST), str(p), "damper.template")


def test_huge_integer_names_the_key(capsys, tmp_path):
    p = mutated(tmp_path, "bore_diameter_mm = 30.0", "bore_diameter_mm = " + "9" * 400)
    assert_clean(*rc_err(capsys, "simulate", str(p), *FAST), str(p), "geometry.bore_diameter_mm")


def test_huge_integer_in_a_stack_names_the_key(capsys, tmp_path):
    p = mutated(tmp_path, "od_mm = 20.0", "od_mm = " + "9" * 400)
    assert_clean(*rc_err(capsys, "simulate", str(p), *FAST), str(p), "od_mm")


def test_non_utf8_definition_names_the_file(capsys, tmp_path):
    p = tmp_path / "d.toml"
    p.write_bytes(DAMPER_A.read_bytes().replace(b"[geometry]", b"[geometry]\n# caf\xe9", 1))
    rc, _, err = run_cli(capsys, "simulate", str(p), *FAST)
    assert_clean(rc, err, str(p), "UTF-8")


def test_deep_nesting_names_the_file(capsys, tmp_path):
    p = tmp_path / "d.toml"
    p.write_text(DAMPER_A.read_text() + "\nx = " + "[" * 5000 + "]" * 5000 + "\n")
    rc, _, err = run_cli(capsys, "simulate", str(p), *FAST)
    assert_clean(rc, err, str(p), "nested")


def test_set_on_a_table_is_a_clean_error(capsys):
    assert_clean(
        *rc_err(capsys, "simulate", "damper_a", *FAST, "--set", "valves.piston_rebound=1"),
        "valves.piston_rebound",
        "table",
    )


def test_set_on_a_list_entry_is_a_clean_error(capsys):
    assert_clean(
        *rc_err(capsys, "simulate", "damper_a", *FAST, "--set", "valves.piston_rebound.stack.shims[0]=1"), "shims[0]"
    )


def test_set_out_of_range_od_is_a_clean_error(capsys):
    rc, _, err = run_cli(
        capsys, "simulate", "damper_a", *FAST, "--set", "valves.piston_rebound.stack.shims[0].od_mm=1e30"
    )
    assert_clean(rc, err, "shims[0].od_mm")


def test_set_missing_index_is_a_clean_error(capsys):
    assert_clean(
        *rc_err(capsys, "simulate", "damper_a", *FAST, "--set", "valves.piston_rebound.stack.shims[99].od_mm=20"),
        "shims[99]",
    )


def test_definition_error_api():
    with pytest.raises(DefinitionError, match="damper.template"):
        Definition({"damper": {"name": "x", "template": ["twin_tube"]}})


# ---------------------------------------------------------------- stack files
def test_stack_missing_file(capsys, tmp_path):
    p = tmp_path / "nope.toml"
    assert_clean(*rc_err(capsys, "stack", str(p)), str(p), "not found")


# ---------------------------------------------------------------- measured
def _csv(tmp_path, rows, header="Time (s),Displacement (mm),Force (N)"):
    t = np.arange(400) * 1e-3
    lines = [header] + [f"{a:.6f},{10 * np.sin(31.4 * a):.6f},{1000 * np.cos(31.4 * a):.3f}" for a in t]
    for k, v in rows.items():
        lines[k] = v
    p = tmp_path / "run.csv"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def test_huge_field_names_row_and_column(tmp_path):
    p = _csv(tmp_path, {5: "0.004," + "1" * 200_000 + ",1"})
    with pytest.raises(MeasurementError, match=r"row 6, column 'Displacement \(mm\)'.*characters"):
        read_measurement(p)


def test_huge_field_on_the_cli(capsys, tmp_path):
    p = _csv(tmp_path, {5: "0.004," + "1" * 200_000 + ",1"})
    rc, _, err = run_cli(capsys, "fvc", "build", "--measured", str(p), "--out", str(tmp_path / "f.csv"))
    assert_clean(rc, err, str(p), "row 6")


def test_arabic_indic_digits_are_not_numbers(tmp_path):
    p = _csv(tmp_path, {7: "0.006,\u0661\u0662.5,1"})
    with pytest.raises(MeasurementError, match=r"row 8, column 'Displacement \(mm\)'.*ASCII"):
        read_measurement(p)


def test_finiteness_is_checked_after_unit_scaling(tmp_path):
    p = _csv(tmp_path, {9: "0.008,1.0,1e306"}, header="Time (s),Displacement (mm),Force (kN)")
    with pytest.raises(MeasurementError, match=r"row 10, column 'Force \(kN\)'.*not finite after unit scaling"):
        read_measurement(p)


# ---------------------------------------------------------------- flags
@pytest.mark.parametrize(
    "flag,value",
    [
        ("--rtol", "nan"),
        ("--rtol", "0"),
        ("--rtol", "-1"),
        ("--rtol", "0.5"),
        ("--cycles", "0"),
        ("--samples-per-cycle", "1"),
        ("--samples-per-cycle", "19"),
        ("--sine", "8@1e9"),
        ("--sine", "nan@1"),
        ("--sine", "\u0668@\u0661"),
        ("--offset-mm", "inf"),
        ("--atol-bar", "-1"),
        ("--cycles", "9" * 400),
    ],
)
def test_bad_flag_values_name_the_flag(capsys, flag, value):
    argv = ["simulate", "damper_a", *FAST]
    if flag in argv:
        argv[argv.index(flag) + 1] = value
    else:
        argv += [flag, value]
    rc, _, err = run_cli(capsys, *argv)
    assert_clean(rc, err, flag)


def test_flag_checks_are_physical():
    assert cli._sine("15@6") == (15.0, 6.0)
    with pytest.raises(Exception, match="peak velocity"):
        cli._sine("100@20")  # 2 pi 20 Hz 0.1 m = 12.6 m/s > 10 m/s
    assert cli._rtol("1e-4") == 1e-4
    assert cli._SPC("20") == 20


@pytest.mark.parametrize(
    "cmd",
    [
        ["simulate", "damper_a", *FAST, "--out"],
        ["simulate", "damper_a", *FAST, "--plot"],
        ["dyno", "damper_a", "--out"],
        ["export-fmu", "damper_a", "--out"],
    ],
)
def test_unwritable_out_is_a_clean_error(capsys, tmp_path, cmd):
    if os.geteuid() == 0:
        target = "/proc/damperlab-out" + (".csv" if cmd[0] == "simulate" else "")  # even root cannot write here
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        target = str(ro / "x")
    rc, _, err = run_cli(capsys, *cmd, target)
    assert_clean(rc, err, "damperlab-out" if os.geteuid() == 0 else "ro")


def test_directory_as_out_file_is_a_clean_error(capsys, tmp_path):
    rc, _, err = run_cli(capsys, "simulate", "damper_a", *FAST, "--out", str(tmp_path))
    assert_clean(rc, err, str(tmp_path), "folder")


def test_debug_shows_the_traceback(capsys, tmp_path):
    p = tmp_path / "nope.toml"
    with pytest.raises(DefinitionError):
        cli.main(["--debug", "stack", str(p)])


def test_cycles_zero_never_reaches_json(capsys):
    """``--cycles 0`` gave an energy error of NaN and a JSON encoder failure."""
    rc, out, err = run_cli(capsys, "simulate", "damper_a", "--sine", "5@1", "--cycles", "0", "--json")
    assert_clean(rc, err, "--cycles")
    assert out == ""


def test_run_length_is_bounded_by_its_samples_not_its_cycles(capsys):
    """The bound is the outputs' memory: (settle + cycles) x samples per cycle <= 20 M samples
    (dyno.MAX_RUN_SAMPLES).  300 s of 8 mm @ 30 Hz (9000 cycles, 200 samples a cycle: 1.8 M
    samples) is a run the speed benchmarks use and must pass the check; 200 000 cycles
    (40 M samples) is refused before anything runs."""
    from damperlab import dyno

    spec = dyno.RunSpec(0, 8, 30)
    dyno.check_run_options(spec, 3, 9000, 200)  # no exception
    assert cli._CYCLES("9000") == 9000
    with pytest.raises(ValueError, match="40000600 output samples, above 20000000"):
        dyno.check_run_options(spec, 3, 200_000, 200)
    rc, out, err = run_cli(capsys, "simulate", "damper_a", "--sine", "5@1", "--cycles", "200000", "--json")
    assert_clean(rc, err, "output samples")
    assert out == ""


# ---------------------------------------------------------------- Damper.simulate
@pytest.fixture(scope="module")
def damper():
    return Damper.load("damper_a")


def _series(n=50):
    t = np.linspace(0, 0.1, n)
    x = 0.005 * np.sin(2 * np.pi * 10 * t)
    return t, x, 0.005 * 2 * np.pi * 10 * np.cos(2 * np.pi * 10 * t)


@pytest.mark.parametrize(
    "case,match",
    [
        ("short_v", "v has 49 samples but t has 50"),
        ("short_x", "x has 49 samples but t has 50"),
        ("2d", "1-D"),
        ("empty", "at least 2 samples"),
        ("one", "at least 2 samples"),
        ("nan_v", r"v\[3\] = nan is not finite"),
        ("t_back", "strictly increasing"),
        ("t_dup", "strictly increasing"),
        ("short_a", "a has 10 samples"),
    ],
)
def test_simulate_checks_its_inputs(damper, case, match):
    t, x, v = _series()
    a = None
    if case == "short_v":
        v = v[:-1]
    elif case == "short_x":
        x = x[:-1]
    elif case == "2d":
        t, x, v = t[None, :], x[None, :], v[None, :]
    elif case == "empty":
        t, x, v = t[:0], x[:0], v[:0]
    elif case == "one":
        t, x, v = t[:1], x[:1], v[:1]
    elif case == "nan_v":
        v = v.copy()
        v[3] = np.nan
    elif case == "t_back":
        t = t.copy()
        t[10] = t[8]
    elif case == "t_dup":
        t = t.copy()
        t[10] = t[9]
    elif case == "short_a":
        a = np.zeros(10)
    with pytest.raises(ValueError, match=match):
        damper.simulate(t, x, v, a)


def test_simulate_accepts_a_plain_series(damper):
    t, x, v = _series()
    r = damper.simulate(list(t), list(x), list(v))
    assert r.F.shape == t.shape and np.isfinite(r.F).all()


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"cycles": 0}, "cycles"),
        ({"samples_per_cycle": 1}, "samples_per_cycle"),
        ({"settle_cycles": -1}, "settle_cycles"),
    ],
)
def test_run_sine_refuses_meaningless_options(damper, kw, match):
    """samples_per_cycle 1 gave a positive 'compression' peak, cycles 0 an energy error of NaN."""
    from damperlab import dyno

    with pytest.raises(ValueError, match=match):
        dyno.run_sine(damper, dyno.RunSpec(0, 5, 1), **kw)


def test_run_sine_refuses_impossible_velocity(damper):
    from damperlab import dyno

    with pytest.raises(ValueError, match="peak velocity"):
        dyno.run_sine(damper, dyno.RunSpec(0, 8, 1e9))
