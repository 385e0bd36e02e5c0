# SPDX-License-Identifier: Apache-2.0
"""`damperlab schema`: every definition key with unit, default, range and meaning.

Expected values come from the schema tables themselves (every key of every
template is listed once, with the tuple the validator uses) and from the
user manual, whose key reference must equal the generated one.
"""

import json
import runpy
from pathlib import Path

from damperlab import cli, templates
from damperlab.definition import REQUIRED, schema_markdown, schema_rows, template_schema, valve_schema

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_rows_are_the_validators_schema():
    for name in templates.names():
        rows = {r["key"]: r for r in schema_rows(name)}
        schemas, _ = template_schema(name)
        expected = {f"{t}.{k}": e for t, keys in schemas.items() for k, e in keys.items()}
        t = templates.get(name)
        for v in t.valves:
            expected |= {f"valves.{v.name}.{k}": e for k, e in valve_schema(t, v.kind).items()}
        assert set(rows) == set(expected)
        for key, (unit, default, lo, hi, meaning) in expected.items():
            r = rows[key]
            assert (r["unit"], r["min"], r["max"], r["meaning"]) == (unit, lo, hi, meaning)
            assert r["required"] == (default is REQUIRED)
            if default is not REQUIRED:
                assert r["default"] == default


def test_all_templates_merge_keys_once():
    rows = schema_rows()
    keys = [r["key"] for r in rows]
    assert len(keys) == len(set(keys))
    shared = next(r for r in rows if r["key"] == "oil.density_kg_m3")
    assert shared["templates"] == sorted(templates.names())


def test_manual_key_reference_is_the_generated_one():
    mod = runpy.run_path(str(DOCS / "update_key_reference.py"))
    text = (DOCS / "user-manual.md").read_text(encoding="utf-8")
    assert mod["committed"](text) == schema_markdown(), (
        "docs/user-manual.md's key reference is stale: run python docs/update_key_reference.py"
    )


def test_cli_schema_json_and_errors(capsys):
    assert cli.main(["schema", "mono_tube", "--json"]) == 0
    out = capsys.readouterr()
    d = json.loads(out.out)
    assert d["template"] == "mono_tube" and d["keys"] == json.loads(json.dumps(schema_rows("mono_tube")))
    assert cli.main(["schema", "twin_tub"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "twin_tub" in err and "twin_tube" in err
    assert cli.main(["schema", "--markdown"]) == 0
    assert capsys.readouterr().out == schema_markdown()
