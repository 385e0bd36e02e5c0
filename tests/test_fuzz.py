# SPDX-License-Identifier: Apache-2.0
"""Property tests of the readers and the flag parsers on hostile input (short budget; benchmarks/fuzz.py runs long).

The property in each: the input is either accepted with finite values inside
their bounds, or refused with the project's own error type (DefinitionError,
MeasurementError, ArgumentTypeError) whose message names where.  Any other
exception is a failure.
"""

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from damperlab import cli, shimstack
from damperlab.definition import Definition, builtin
from damperlab.errors import DefinitionError, MeasurementError
from damperlab.io.measured import read_measurement

BUDGET = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
TEXT = builtin("damper_a").read_text()
NUMERIC_LINES = [
    i for i, ln in enumerate(TEXT.splitlines()) if "=" in ln and ln.split("=")[1].strip()[:1] in "-0123456789"
]

toml_values = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.sampled_from(
        [
            "nan",
            "inf",
            "-inf",
            "1" + "0" * 400,
            "[1.0]",
            "[[[[1]]]]",
            "{a = 1}",
            "true",
            '"x"',
            '"\u0661\u0662"',
            "[" * 300 + "]" * 300,
            "-0.0",
            "1e309",
        ]
    ),
    st.integers(min_value=-(10**500), max_value=10**500).map(str),
)


def _write(data: bytes, suffix=".toml") -> Path:
    fd = tempfile.NamedTemporaryFile(delete=False, suffix=suffix)
    fd.write(data)
    fd.close()
    return Path(fd.name)


@BUDGET
@given(line=st.sampled_from(NUMERIC_LINES), value=toml_values)
def test_definition_value_mutations(line, value):
    lines = TEXT.splitlines()
    lines[line] = lines[line].split("=")[0] + "= " + value
    p = _write(("\n".join(lines) + "\n").encode())
    try:
        d = Definition.load(p)
    except DefinitionError as exc:
        assert str(p) in str(exc)
    else:
        for table in ("geometry", "oil", "gas"):
            for k, v in d.data[table].items():
                assert not isinstance(v, float) or math.isfinite(v), (table, k)
    finally:
        p.unlink()


@BUDGET
@given(pos=st.integers(0, len(TEXT.encode()) - 1), junk=st.binary(min_size=1, max_size=8))
def test_definition_byte_mutations(pos, junk):
    raw = TEXT.encode()
    p = _write(raw[:pos] + junk + raw[pos:])
    try:
        Definition.load(p)
    except DefinitionError as exc:
        assert str(p) in str(exc)
    finally:
        p.unlink()


stack_values = st.one_of(
    st.floats(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.text(max_size=5),
    st.lists(st.floats(), max_size=2),
    st.booleans(),
    st.none(),
)


@BUDGET
@given(
    key=st.sampled_from(
        [
            "clamp_diameter_mm",
            "seat_diameter_mm",
            "young_modulus_GPa",
            "poisson_ratio",
            "max_lift_mm",
            "preload_mm",
            "od_mm",
            "thickness_mm",
            "count",
            "bleed_area_mm2",
            "rate_N_per_mm",
            "preload_N",
            "diameter_mm",
        ]
    ),
    value=stack_values,
)
def test_stack_reader_values(key, value):
    table = {
        "clamp_diameter_mm": 8.0,
        "seat_diameter_mm": 20.0,
        "young_modulus_GPa": 206.0,
        "poisson_ratio": 0.3,
        "shims": [{"od_mm": 22.0, "thickness_mm": 0.2, "count": 2}],
        "spring": {"rate_N_per_mm": 20.0, "preload_N": 30.0, "diameter_mm": 12.0},
    }
    if key in ("od_mm", "thickness_mm", "count", "bleed_area_mm2"):
        table["shims"][0][key] = value
    elif key in ("rate_N_per_mm", "preload_N", "diameter_mm"):
        table["spring"][key] = value
    else:
        table[key] = value
    try:
        s = shimstack.parse_stack(table, file="s.toml")
    except DefinitionError as exc:
        assert ("s.toml" in str(exc) and key in str(exc)) or "seat" in str(exc) or "port" in str(exc)
    else:
        assert len(s.shims) <= shimstack.MAX_SHIMS
        for sh in s.shims:
            assert sh.od_m <= shimstack.MAX_STACK_DIAMETER_MM * 1e-3
            assert sh.thickness_m <= 0.5 * (sh.od_m - s.clamp_diameter_m) / 2 + 1e-15


def _csv_rows(n=60):
    t = np.arange(n) * 1e-3
    return [f"{a:.6f},{10 * np.sin(60 * a):.6f},{1000 * np.cos(60 * a):.3f}" for a in t]


@BUDGET
@given(
    row=st.integers(0, 59),
    col=st.integers(0, 2),
    cell=st.one_of(
        st.text(max_size=30),
        st.sampled_from(["1e306", "-1e306", "nan", "\u0661\u0662", "1" * 5000, "\x00", "1,2", '"', "inf"]),
    ),
    unit=st.sampled_from(["N", "kN", "lbf"]),
)
def test_measured_reader_cells(row, col, cell, unit):
    rows = _csv_rows()
    parts = rows[row].split(",")
    parts[col] = cell
    rows[row] = ",".join(parts)
    p = _write(("\n".join([f"Time (s),Displacement (mm),Force ({unit})"] + rows) + "\n").encode("utf-8"), suffix=".csv")
    try:
        m = read_measurement(p)
    except MeasurementError as exc:
        assert str(p) in str(exc)
    else:
        for a in (m.t, m.x, m.v, m.F):
            assert np.isfinite(a).all()
    finally:
        p.unlink()


@BUDGET
@given(text=st.text(max_size=20) | st.sampled_from(["nan", "inf", "1e400", "\u0661", "0", "-1", "1" * 400]))
def test_flag_values(text):
    for parse, check in [
        (cli._number, lambda v: math.isfinite(v)),
        (cli._rtol, lambda v: 0 < v < 0.1),
        (cli._CYCLES, lambda v: 1 <= v <= 1_000_000),
        (cli._SPC, lambda v: v >= cli.MIN_SAMPLES_PER_CYCLE),
        (cli._floats, lambda v: all(math.isfinite(x) for x in v)),
        (cli._sine, lambda v: 2 * math.pi * v[0] * v[1] * 1e-3 <= cli.MAX_PEAK_VELOCITY_M_S),
    ]:
        try:
            v = parse(text)
        except argparse.ArgumentTypeError:
            continue
        assert text.isascii() and check(v), (parse, text, v)
