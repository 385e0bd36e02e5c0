# SPDX-License-Identifier: Apache-2.0
"""Fast start: what a command imports, and the lift-table cache.

Expected values are invariants: the cached table equals the solved one
exactly (JSON stores floats by repr), a corrupt entry is recomputed, and
``--help`` / a warm simulate import none of the heavy modules.  No timing.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

from damperlab import shimstack
from damperlab.shimstack import cache

STACK = {
    "clamp_diameter_mm": 10.0,
    "seat_diameter_mm": 22.0,
    "port_inner_diameter_mm": 14.0,
    "port_outer_diameter_mm": 20.0,
    "young_modulus_GPa": 206.0,
    "poisson_ratio": 0.3,
    "shims": [{"od_mm": 24.0, "thickness_mm": 0.2, "count": 2}, {"od_mm": 20.0, "thickness_mm": 0.15}],
}


@pytest.fixture
def stack():
    return shimstack.parse_stack(STACK)


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("DAMPERLAB_CACHE", str(tmp_path))
    monkeypatch.delenv("DAMPERLAB_NO_CACHE", raising=False)
    return tmp_path


def _same(a, b):
    for f in ("dp_Pa", "lift_m", "breakpoints_Pa", "seat_closed", "on_stop", "events_Pa"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert a.contact_sets == b.contact_sets
    assert a.contact_radii_m == b.contact_radii_m


def test_cached_table_equals_solved_table_exactly(stack, cache_dir):
    solved = shimstack.lift_table(stack)
    first = shimstack.cached_lift_table(stack)  # solves and stores
    files = list(cache_dir.glob("*.json"))
    assert len(files) == 1
    second = shimstack.cached_lift_table(stack)  # reads
    _same(solved, first)
    _same(solved, second)


def test_key_changes_with_content_and_solver_version(stack, monkeypatch):
    k = cache.stack_key(stack, 200e5, 40)
    other = shimstack.parse_stack(dict(STACK, seat_diameter_mm=22.5))
    assert cache.stack_key(other, 200e5, 40) != k
    assert cache.stack_key(stack, 100e5, 40) != k
    assert cache.stack_key(stack, 200e5, 41) != k
    monkeypatch.setattr(cache, "SOLVER_VERSION", "lift-table-test")
    assert cache.stack_key(stack, 200e5, 40) != k
    # the file a stack came from is not its content
    same = shimstack.parse_stack(STACK, file="elsewhere.toml", key="valves.x.stack")
    monkeypatch.undo()
    assert cache.stack_key(same, 200e5, 40) == k


@pytest.mark.parametrize(
    "garbage", ["", "{not json", '{"key": "x", "table": {}}', '{"key": "K", "table": {"dp_Pa": [0, 1]}}']
)
def test_corrupt_entry_is_recomputed(stack, cache_dir, garbage):
    solved = shimstack.lift_table(stack)
    shimstack.cached_lift_table(stack)
    (path,) = cache_dir.glob("*.json")
    path.write_text(garbage.replace("K", path.stem), encoding="utf-8")
    got = shimstack.cached_lift_table(stack)
    _same(solved, got)
    assert json.loads(path.read_text())["key"] == path.stem  # rewritten whole


def test_tampered_lift_is_not_trusted_when_key_differs(stack, cache_dir):
    shimstack.cached_lift_table(stack)
    (path,) = cache_dir.glob("*.json")
    d = json.loads(path.read_text())
    d["key"] = "0" * 64
    path.write_text(json.dumps(d))
    assert cache.load(path.stem) is None


def test_disabled_cache_writes_nothing(stack, cache_dir, monkeypatch):
    monkeypatch.setenv("DAMPERLAB_NO_CACHE", "1")
    shimstack.cached_lift_table(stack)
    assert list(cache_dir.iterdir()) == []
    monkeypatch.delenv("DAMPERLAB_NO_CACHE")
    cache.set_enabled(False)
    try:
        shimstack.cached_lift_table(stack)
        assert list(cache_dir.iterdir()) == []
    finally:
        cache.set_enabled(True)


HEAVY = ("scipy.signal", "scipy.stats", "scipy.optimize", "matplotlib", "scipy.sparse")


def _imported_after(argv, env_cache):
    code = (
        "import sys, runpy; sys.argv = ['damperlab'] + %r\n"
        "from damperlab import cli\n"
        "try:\n    cli.main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
        "print('MODULES', ' '.join(sorted(sys.modules)), file=sys.stderr)\n"
    ) % (argv,)
    import os

    env = dict(os.environ, DAMPERLAB_CACHE=str(env_cache))
    env.pop("DAMPERLAB_NO_CACHE", None)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    line = [ln for ln in p.stderr.splitlines() if ln.startswith("MODULES ")][-1]
    return set(line.split()[1:]), p


def test_help_imports_no_heavy_module(tmp_path):
    mods, _ = _imported_after(["--help"], tmp_path)
    assert not [m for m in mods if m.startswith(HEAVY)]
    assert "damperlab.model" not in mods


def test_warm_simulate_imports_no_heavy_module(tmp_path):
    argv = ["simulate", "damper_b", "--sine", "15@6", "--cycles", "1", "--settle-cycles", "0", "--json"]
    cold, p1 = _imported_after(argv, tmp_path)
    assert "scipy.optimize" in cold  # the stacks were solved
    warm, p2 = _imported_after(argv, tmp_path)
    assert not [m for m in warm if m.startswith(HEAVY)], p2.stderr[-2000:]
    times = ("wall_time_s", "command_time_s")  # the only values a cache may change
    cold_out, warm_out = json.loads(p1.stdout), json.loads(p2.stdout)
    assert {k: v for k, v in cold_out.items() if k not in times} == {
        k: v for k, v in warm_out.items() if k not in times
    }


def test_no_cache_flag_anywhere_leaves_the_cache_empty(tmp_path):
    argv = ["simulate", "damper_b", "--sine", "15@6", "--cycles", "1", "--settle-cycles", "0", "--json", "--no-cache"]
    _, p = _imported_after(argv, tmp_path)
    assert json.loads(p.stdout)["damper"]
    assert list(tmp_path.iterdir()) == []
