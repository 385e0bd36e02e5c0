# SPDX-License-Identifier: Apache-2.0
"""One CLI grammar: built-in names and --set in every command, help that gives units and defaults.

Expected values are invariants: a built-in name reads the same file as its
path; an override through --set equals the same edit made in a copy of the
file; help text is checked option by option from the parser itself.
"""

import argparse
import json
import re
from pathlib import Path

import pytest

import damperlab
from damperlab import cli, shimstack
from damperlab.definition import builtin
from damperlab.vehicle import Vehicle

REPO = Path(__file__).resolve().parents[1]


def run_cli(capsys, *argv):
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_stack_takes_a_builtin_name_and_set(capsys, tmp_path):
    rc, out, err = run_cli(capsys, "stack", "damper_a", "--valve", "piston_rebound", "--dp-bar", "1,5,20", "--json")
    assert rc == 0 and err == ""
    by_name = json.loads(out)
    rc, out, _ = run_cli(
        capsys,
        "stack",
        str(REPO / "dampers" / "damper_a.toml"),
        "--valve",
        "piston_rebound",
        "--dp-bar",
        "1,5,20",
        "--json",
    )
    assert json.loads(out) == by_name
    # --set equals the same edit made in a copy of the file
    key = "valves.piston_rebound.stack.shims[0].thickness_mm"
    rc, out, _ = run_cli(
        capsys, "stack", "damper_a", "--valve", "piston_rebound", "--dp-bar", "1,5,20", "--set", f"{key}=0.3", "--json"
    )
    overridden = json.loads(out)
    d = damperlab.Definition.load(REPO / "dampers" / "damper_a.toml")
    old = d.data["valves"]["piston_rebound"]["stack"]["shims"][0]["thickness_mm"]
    assert old != 0.3
    edited = tmp_path / "damper_a.toml"
    d.set(key, 0.3)
    edited.write_text(_toml(d.data))
    rc, out, _ = run_cli(capsys, "stack", str(edited), "--valve", "piston_rebound", "--dp-bar", "1,5,20", "--json")
    assert json.loads(out)["lift_mm"] == overridden["lift_mm"]
    assert overridden["lift_mm"] != by_name["lift_mm"]


def _toml(data, prefix=""):
    """A minimal TOML writer for the definition's plain tables (strings, numbers, bools, lists of tables)."""
    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    out = "\n".join(lines) + "\n"
    for k, v in tables:
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out += f"\n[{name}]\n" + _toml(v, name + ".")
        else:
            for item in v:
                out += f"\n[[{name}]]\n" + _toml(item, name + ".")
    return out


def test_stack_file_set_changes_the_stack(capsys):
    f = str(REPO / "dampers" / "stacks" / "example_stack.toml")
    base = shimstack.select_stack(f)
    st = shimstack.select_stack(f, overrides=["stack.shims[1].thickness_mm=0.3"])
    assert base.shims[1].thickness_m != 0.3e-3
    assert st.shims[1].thickness_m == pytest.approx(0.3e-3, rel=1e-15)
    rc, _, err = run_cli(capsys, "stack", f, "--set", "stack.shims[99].thickness_mm=0.3")
    assert rc == 2 and "stack.shims[99].thickness_mm" in err and err.count("\n") == 1


def test_rig_takes_a_builtin_vehicle_and_set():
    by_name = Vehicle.load("passenger_car")
    by_path = Vehicle.load(REPO / "vehicles" / "passenger_car.toml")
    assert by_name.sprung_mass_kg == by_path.sprung_mass_kg
    heavier = Vehicle.load("passenger_car", ["body.sprung_mass_kg=1500"])
    assert heavier.sprung_mass_kg == 1500.0 != by_name.sprung_mass_kg
    with pytest.raises(damperlab.DefinitionError, match="no built-in vehicle"):
        Vehicle.load("no_such_car")


def test_builtin_vehicles_ship_with_the_package():
    """Where the package holds its dampers (an installed wheel), it holds the vehicles too."""
    pkg = Path(damperlab.__file__).resolve().parent
    if not (pkg / "dampers").is_dir():
        pytest.skip("source tree: built-ins are read from the repository")
    assert (pkg / "vehicles" / "passenger_car.toml").is_file()
    assert builtin("passenger_car", "vehicles").parent == pkg / "vehicles"


def _options(parser, path=()):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _options(sub, path + (name,))
        elif a.option_strings and not isinstance(a, argparse._HelpAction):
            yield path, a


def test_every_option_of_every_command_states_its_default():
    checked = 0
    for path, a in _options(cli.build_parser()):
        text = a.help or ""
        assert a.required or "default" in text, f"{' '.join(path)} {a.option_strings[0]}: help gives no default"
        if a.default not in (None, False, argparse.SUPPRESS) and "%(default)" not in text:
            shown = a.default if not isinstance(a.default, list) else ",".join(f"{x:g}" for x in a.default)
            assert str(shown) in text, f"{' '.join(path)} {a.option_strings[0]}: default {a.default} not shown"
        checked += 1
    assert checked >= 130  # every option of every command (139 when this was written)


@pytest.mark.parametrize("opt", ["--sine", "--cycles", "--settle-cycles", "--samples-per-cycle", "--offset-mm"])
def test_run_options_name_their_unit_or_count(capsys, opt):
    with pytest.raises(SystemExit):
        cli.main(["simulate", "--help"])
    out = re.sub(r"\s+", " ", capsys.readouterr().out)
    i = out.index(opt + " ", out.index("options:"))
    seg = out[i : i + 220]
    assert re.search(r"\b(mm|Hz|cycles|samples)\b", seg), seg
    assert "default" in seg or "required" in seg, seg
