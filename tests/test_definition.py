# SPDX-License-Identifier: Apache-2.0
"""Definition files: bad input gets the file, the line, the key, the value and the reason."""

import pytest

from damperlab import Damper, DefinitionError
from damperlab.definition import Definition, builtin

A = builtin("damper_a")


def write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def edited(tmp_path, old, new):
    text = A.read_text()
    assert old in text, old
    return write(tmp_path, text.replace(old, new, 1))


def test_builtins_load():
    for name in ("damper_a", "damper_b"):
        d = Damper.load(name)
        assert d.compile().n_states == 4


def test_missing_key(tmp_path):
    p = edited(tmp_path, "bore_diameter_mm = 30.0\n", "")
    with pytest.raises(DefinitionError) as e:
        Definition.load(p)
    msg = str(e.value)
    assert str(p) in msg and "geometry.bore_diameter_mm" in msg and "missing required key" in msg


def test_unknown_key_suggests(tmp_path):
    p = edited(tmp_path, "rod_diameter_mm = 12.5", "rod_diamter_mm = 12.5")
    with pytest.raises(DefinitionError) as e:
        Definition.load(p)
    msg = str(e.value)
    assert "geometry.rod_diamter_mm" in msg and "did you mean 'rod_diameter_mm'" in msg
    # the line of the offending key is named: file:line
    line = next(i for i, l in enumerate(p.read_text().splitlines(), 1) if l.startswith("rod_diamter_mm"))
    assert f"{p}:{line}" in msg


def test_unknown_table_suggests(tmp_path):
    p = edited(tmp_path, "[friction]", "[fricton]")
    with pytest.raises(DefinitionError, match=r"did you mean 'friction'"):
        Definition.load(p)


@pytest.mark.parametrize(
    "old,new,key,reason",
    [
        ("rod_diameter_mm = 12.5", "rod_diameter_mm = 31.0", "geometry.rod_diameter_mm", "thinner than the bore"),
        (
            "reservoir_outer_diameter_mm = 44.0",
            "reservoir_outer_diameter_mm = 30.0",
            "geometry.reservoir_outer_diameter_mm",
            "reservoir volume would be negative",
        ),
        (
            "rebound_chamber_length_mm = 100.0",
            "rebound_chamber_length_mm = 80.0",
            "geometry.rebound_chamber_length_mm",
            "zero or negative volume",
        ),
        ("oil_level_rel = 0.55", "oil_level_rel = 0.95", "gas.oil_level_rel", "reservoir would overfill"),
        ("gap_mm = 0.015", "gap_mm = -0.01", "leakage.gap_mm", "below the physical range"),
        ("preload_bar_gauge = 6.0", 'preload_bar_gauge = "six"', "gas.preload_bar_gauge", "must be a number"),
        ("od_mm = 20.0", "od_mm = 8.0", "valves.piston_rebound.stack.shims[0].od_mm", "inside the clamp"),
        (
            "thickness_mm = 0.12",
            "thickness_mm = 0.0",
            "valves.piston_compression.stack.shims[0].thickness_mm",
            "thickness must be > 0",
        ),
    ],
)
def test_impossible_values(tmp_path, old, new, key, reason):
    p = edited(tmp_path, old, new)
    with pytest.raises(DefinitionError) as e:
        Damper.load(p).compile()
    msg = str(e.value)
    assert str(p) in msg and key in msg and reason in msg, msg


def test_override_by_key_path_and_alias():
    d = Definition.load(A, ["gas.preload_bar_gauge=6.9", "K1=1.1", "s_rel=0.5"])
    assert d.get("gas.preload_bar_gauge") == 6.9
    assert d.get("valves.piston_rebound.area_gain") == 1.1
    assert d.get("gas.oil_level_rel") == 0.5


def test_override_unknown_key_is_an_error():
    with pytest.raises(DefinitionError, match=r"did you mean 'preload_bar_gauge'"):
        Definition.load(A, ["gas.preload_bar=6.9"])


def test_unknown_integrator(tmp_path):
    with pytest.raises(DefinitionError, match=r"solver.method.*unknown integrator"):
        Definition.load(A, ["solver.method='euler'"])
    with pytest.raises(DefinitionError, match=r"solver.cosim_method.*unknown integrator"):
        Definition.load(A, ["solver.cosim_method='euler'"])


def test_not_toml(tmp_path):
    p = write(tmp_path, "this is = = not toml")
    with pytest.raises(DefinitionError, match="not valid TOML"):
        Definition.load(p)


def test_missing_valve(tmp_path):
    text = A.read_text()
    cut = text.index("# ---- valve 4")
    p = write(tmp_path, text[:cut])
    with pytest.raises(DefinitionError, match=r"valves.base_intake.*required valve is missing"):
        Definition.load(p)
