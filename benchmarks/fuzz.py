# SPDX-License-Identifier: Apache-2.0
"""Hostile-input campaign against the ``damperlab`` command line, for long runs.

Each case is a command line with files made for it (a mutated damper
definition, stack file or measured CSV, or a bad flag value).  It runs in its
own process with a time limit and is counted as one of

* ``clean error``: exit 2 and one ``damperlab: error: ...`` line, no traceback;
* ``traceback``: a Python traceback or an internal error reached the user;
* ``crash``: killed by a signal (segfault, abort);
* ``hang``: more than ``--timeout`` seconds of CPU time (or 20x that of wall time);
* (a case runs with 2 GiB of address space: a blow-up ends as a MemoryError traceback);
* ``nonsense``: exit 0 although the input is impossible, or NaN/inf in the output;
* ``accepted``: exit 0 on an input that is extreme but physical (not a failure).

Every case is built to be bad except the few marked physical, so on a sound
program ``clean error`` + ``accepted`` equal ``tried``.  The CI tests run the
same generators in-process with a small hypothesis budget
(``tests/test_fuzz.py``); this script is the long run.

Usage::

    python benchmarks/fuzz.py --n 200 --seed 1            # the installed damperlab
    python benchmarks/fuzz.py --src /path/to/src --lib /path/to/libdamperlab_core.so

It prints one line per failing case and the counts at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DAMPER = REPO / "dampers" / "damper_a.toml"

HOSTILE_NUMBERS = [
    "nan",
    "inf",
    "-inf",
    "-1.0",
    "0",
    "1e30",
    "1e306",
    "-1e306",
    "1" + "0" * 400,
    '"12"',
    "[1.0]",
    "[[[[1]]]]",
    "{a = 1}",
    "true",
    "1e-300",
    '"\u0661\u0662"',
]

STACK = """[stack]
clamp_diameter_mm = 8.0
seat_diameter_mm = 20.0
young_modulus_GPa = 206.0
poisson_ratio = 0.3

[[stack.shims]]
od_mm = 22.0
thickness_mm = 0.2
count = 2

[[stack.shims]]
od_mm = 16.0
thickness_mm = 0.15
"""


def _numeric_lines(text):
    return [i for i, ln in enumerate(text.splitlines()) if re.match(r"^\s*[A-Za-z_0-9]+\s*=\s*[-+0-9.]", ln)]


def _mutate_value(text, rng, value=None):
    lines = text.splitlines()
    i = rng.choice(_numeric_lines(text))
    key = lines[i].split("=")[0]
    lines[i] = f"{key}= {value if value is not None else rng.choice(HOSTILE_NUMBERS)}"
    return "\n".join(lines) + "\n", lines[i].strip()


def definition_case(rng, tmp):
    """A mutated damper definition driven through ``simulate``."""
    text = DAMPER.read_text(encoding="utf-8")
    kind = rng.choice(["value", "value", "value", "bytes", "nesting", "template", "count", "thick", "set"])
    extra = []
    if kind == "value":
        text, what = _mutate_value(text, rng)
        data = text.encode()
    elif kind == "bytes":
        data = bytearray(text.encode())
        for _ in range(rng.randint(1, 4)):
            data[rng.randrange(len(data))] = rng.choice([0xFF, 0xFE, 0xC3, 0x80, 0xE2])
        data, what = bytes(data), "non-UTF-8 bytes"
    elif kind == "nesting":
        n = rng.choice([200, 2000, 20000])
        data, what = (text + f"\n[solver]\nrtol = {'[' * n}{']' * n}\n").encode(), f"nesting {n}"
    elif kind == "template":
        data = re.sub(
            r"(?m)^template = .*$", f"template = {rng.choice(['[1, 2]', '{a = 1}', '3'])}", text, count=1
        ).encode()
        what = "template not a string"
    elif kind == "count":
        c = rng.choice([1000, 10**6, 10**12])
        data = re.sub(r"(od_mm = [0-9.]+\n)", rf"\1count = {c}\n", text, count=1).encode()
        what = f"shim count {c}"
    elif kind == "thick":
        t = rng.choice([50.0, 1e6, 1e30])
        data = re.sub(r"thickness_mm = [0-9.]+", f"thickness_mm = {t}", text, count=1).encode()
        what = f"thickness {t}"
    else:
        what = rng.choice(
            [
                "valves.piston_rebound=1",
                "valves.piston_rebound.stack.shims[0].od_mm=1e30",
                "valves.piston_rebound.stack.shims[99].od_mm=20",
                "geometry=[1]",
                "gas.preload_bar_gauge=" + "9" * 400,
                "valves.piston_rebound.stack.shims[0]=1",
            ]
        )
        data = text.encode()
        extra = ["--set", what]
    f = tmp / "def.toml"
    f.write_bytes(data)
    argv = [
        "simulate",
        str(f),
        "--sine",
        "5@1",
        "--cycles",
        "1",
        "--settle-cycles",
        "1",
        "--samples-per-cycle",
        "40",
        "--json",
    ] + extra
    return argv, f"definition {kind}: {what}", False


def stack_case(rng, tmp):
    """A mutated standalone stack file driven through ``stack``."""
    kind = rng.choice(["value", "value", "od", "count", "thick", "missing", "dir"])
    text = STACK
    if kind == "value":
        text, what = _mutate_value(text, rng)
    elif kind == "od":
        v = rng.choice([3e13, 1e6, 500.0])
        text, what = (
            text.replace("od_mm = 22.0", f"od_mm = {v}").replace(
                "seat_diameter_mm = 20.0", f"seat_diameter_mm = {v / 2}"
            ),
            f"od {v}",
        )
    elif kind == "count":
        c = rng.choice([101, 300, 10**9])
        text, what = text.replace("count = 2", f"count = {c}"), f"count {c}"
    elif kind == "thick":
        t = rng.choice([50.0, 1e6, 7.0])
        text, what = text.replace("thickness_mm = 0.2", f"thickness_mm = {t}"), f"thickness {t}"
    f = tmp / "stack.toml"
    if kind == "missing":
        return ["stack", str(tmp / "nope.toml"), "--json"], "stack: missing file", False
    if kind == "dir":
        return ["stack", str(tmp), "--json"], "stack: a folder", False
    f.write_text(text, encoding="utf-8")
    return ["stack", str(f), "--json"], f"stack {kind}: {what}", False


def measured_case(rng, tmp):
    """A hostile measured CSV driven through ``fvc build``."""
    import math

    n = 400
    rows = ["Time (s),Displacement (mm),Force (N)"]
    for k in range(n):
        t = k * 0.001
        rows.append(f"{t:.6f},{10 * math.sin(2 * math.pi * 5 * t):.6f},{1000 * math.cos(2 * math.pi * 5 * t):.3f}")
    kind = rng.choice(["huge", "digits", "scale", "nan", "ragged", "binary"])
    j = rng.randrange(2, n)
    if kind == "huge":
        rows[j] = rows[j].split(",")[0] + "," + "1" * 200000 + ",1"
    elif kind == "digits":
        rows[j] = rows[j].split(",")[0] + ",\u0661\u0662.5,1"
    elif kind == "scale":
        rows[0] = "Time (s),Displacement (mm),Force (kN)"
        rows[j] = rows[j].rsplit(",", 1)[0] + ",1e306"
    elif kind == "nan":
        rows[j] = rows[j].rsplit(",", 1)[0] + ",nan"
    elif kind == "ragged":
        rows[j] = rows[j] + ",1,2"
    f = tmp / "run.csv"
    if kind == "binary":
        f.write_bytes(bytes(rng.randrange(256) for _ in range(4000)))
    else:
        f.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return ["fvc", "build", "--measured", str(f), "--out", str(tmp / "fvc.csv"), "--json"], f"measured {kind}", False


def flag_case(rng, tmp):
    """A bad option value of ``simulate`` / ``stack`` / ``dyno``."""
    base = [
        "simulate",
        "damper_a",
        "--sine",
        "5@1",
        "--cycles",
        "1",
        "--settle-cycles",
        "1",
        "--samples-per-cycle",
        "40",
        "--json",
    ]
    flag, val = rng.choice(
        [
            ("--rtol", "nan"),
            ("--rtol", "0"),
            ("--rtol", "-1"),
            ("--rtol", "inf"),
            ("--cycles", "0"),
            ("--cycles", "-3"),
            ("--samples-per-cycle", "1"),
            ("--samples-per-cycle", "2"),
            ("--sine", "8@1e9"),
            ("--sine", "nan@1"),
            ("--sine", "\u0668@\u0661"),
            ("--atol-bar", "-1"),
            ("--offset-mm", "inf"),
            ("--cycles", "9" * 400),
            ("--out", "/proc/damperlab.csv"),
            ("--out", str(tmp)),
            ("--plot", "/proc/x.png"),
        ]
    )
    argv = list(base)
    if flag in argv:
        argv[argv.index(flag) + 1] = val
    else:
        argv += [flag, val]
    return argv, f"flag {flag} {val}", False


GENERATORS = {"definition": definition_case, "stack": stack_case, "measured": measured_case, "flag": flag_case}


def _nonsense(stdout: str) -> bool:
    """NaN/inf/null where a number belongs, or an energy error beyond 50 %."""
    if re.search(r"\b(NaN|Infinity|inf)\b", stdout):
        return True
    try:
        obj = json.loads(stdout.strip().splitlines()[-1]) if stdout.strip() else {}
    except ValueError:
        return False
    e = obj.get("energy_balance_rel_error") if isinstance(obj, dict) else None
    return (e is None and "energy_balance_rel_error" in obj) or (isinstance(e, float) and abs(e) > 0.5)


def classify(proc_rc, stdout, stderr, physical):
    if proc_rc is None:
        return "hang"
    if proc_rc < 0:
        return "crash"
    if "Traceback (most recent call last)" in stderr or "internal error" in stderr:
        return "traceback"
    if proc_rc == 0:
        return "accepted" if physical and not _nonsense(stdout) else "nonsense"
    lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
    if proc_rc == 2 and lines and lines[-1].startswith(("damperlab: error:", "damperlab ")) and "error" in lines[-1]:
        return "clean error"
    return "traceback"


MEMORY_LIMIT = 2 * 2**30  # bytes of address space per case: a blow-up fails fast instead of swapping


def _limits(cpu_s):
    """Address space and CPU time of a case: a hang is CPU time spent, so a loaded machine is no hang."""

    def apply():
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
        resource.setrlimit(resource.RLIMIT_CPU, (int(cpu_s), int(cpu_s) + 1))

    return apply


def run_case(argv, env, timeout, cwd):
    code = "import sys; from damperlab.cli import main; sys.exit(main(sys.argv[1:]))"
    try:
        p = subprocess.run(
            [sys.executable, "-c", code, *argv],
            capture_output=True,
            text=True,
            env=env,
            timeout=20 * timeout,
            cwd=cwd,
            errors="replace",
            preexec_fn=_limits(timeout),
        )
    except subprocess.TimeoutExpired:
        return None, "", ""
    if p.returncode in (-signal.SIGXCPU, -signal.SIGKILL):
        return None, p.stdout, p.stderr
    return p.returncode, p.stdout, p.stderr


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=80, help="cases to try")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=30.0, help="CPU seconds before a case counts as a hang")
    ap.add_argument("--src", help="a source tree's src/ to test instead of the installed package")
    ap.add_argument("--lib", help="libdamperlab_core.so to use (DAMPERLAB_CORE_LIB)")
    ap.add_argument("--only", choices=sorted(GENERATORS), help="one generator only")
    ap.add_argument("--json", action="store_true", help="print the counts as one JSON object")
    ap.add_argument("--verbose", action="store_true", help="one line per case, not only per failure")
    a = ap.parse_args(argv)
    env = dict(os.environ)
    if a.src:
        env["PYTHONPATH"] = a.src
    if a.lib:
        env["DAMPERLAB_CORE_LIB"] = a.lib
    env["MPLBACKEND"] = "Agg"
    rng = random.Random(a.seed)
    names = [a.only] if a.only else sorted(GENERATORS)
    counts = Counter()
    t0 = time.perf_counter()
    for i in range(a.n):
        gen = names[i % len(names)]
        with tempfile.TemporaryDirectory() as td:
            tmp = Path(td)
            cmd, what, physical = GENERATORS[gen](rng, tmp)
            rc, out, err = run_case(cmd, env, a.timeout, td)
            kind = classify(rc, out, err, physical)
        counts["tried"] += 1
        counts[kind] += 1
        if a.verbose or kind not in ("clean error", "accepted"):
            last = (err.strip().splitlines() or [""])[-1][:160]
            print(f"{kind:11s} {what[:70]:70s} | {last}", file=sys.stderr, flush=True)
    counts["wall_time_s"] = round(time.perf_counter() - t0, 1)
    order = ["tried", "clean error", "accepted", "traceback", "crash", "hang", "nonsense", "wall_time_s"]
    if a.json:
        print(json.dumps({k: counts.get(k, 0) for k in order}))
    else:
        print("  ".join(f"{k}: {counts.get(k, 0)}" for k in order))
    return 0


if __name__ == "__main__":
    sys.exit(main())
