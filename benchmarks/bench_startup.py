# SPDX-License-Identifier: Apache-2.0
"""Benchmark: start-up cost of the command line, as CPU time beyond a bare interpreter.

Prints (never asserts), for each command, the best of N runs of the CPU time
(user + system, of the child process) minus the best of N runs of
``python -c pass`` measured in the same run:

- ``damperlab --help``;
- a one-cycle ``damperlab simulate damper_b --json`` with a warm lift-table
  cache (a private cache folder, filled by one run first);
- the same with ``--no-cache`` (every shim stack solved again: the cost the
  cache removes).

CPU time, not wall time: the machine is shared, and CPU time of a
single-threaded child is what the command itself costs.

Run: ``python benchmarks/bench_startup.py [N]`` (default N = 5).  To see the
figures of another checkout, put its ``src`` first on ``PYTHONPATH``.
Targets: ``--help`` <= 0.5 s; warm one-cycle simulate <= 0.5 s.
"""

import os
import resource
import subprocess
import sys
import tempfile

SIMULATE = ["simulate", "damper_b", "--sine", "15@6", "--cycles", "1", "--settle-cycles", "0", "--json"]


def cpu_of(argv, env):
    """CPU seconds (user + system) of one child process running *argv*."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(argv, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def best(argv, env, n):
    return min(cpu_of(argv, env) for _ in range(n))


def main(n=5):
    cli = [sys.executable, "-m", "damperlab.cli"]
    with tempfile.TemporaryDirectory(prefix="damperlab-bench-cache-") as cache:
        env = dict(os.environ, DAMPERLAB_CACHE=cache)
        env.pop("DAMPERLAB_NO_CACHE", None)
        bare = best([sys.executable, "-c", "pass"], env, n)
        subprocess.run(cli + SIMULATE, env=env, check=True, stdout=subprocess.DEVNULL)  # fill the cache
        cases = [
            ("damperlab --help", cli + ["--help"], env, 0.5),
            ("simulate damper_b, 1 cycle, warm cache", cli + SIMULATE, env, 0.5),
            ("simulate damper_b, 1 cycle, no cache", cli + SIMULATE, dict(env, DAMPERLAB_NO_CACHE="1"), None),
        ]
        print(f"bare interpreter (python -c pass): {bare:.3f} s CPU, best of {n}")
        print(f"{'command':42s} {'CPU s beyond bare':>18s} {'target':>8s}")
        for name, argv, e, target in cases:
            t = best(argv, e, n) - bare
            tgt = f"<= {target:g}" if target is not None else ""
            print(f"{name:42s} {t:18.3f} {tgt:>8s}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
