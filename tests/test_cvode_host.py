# SPDX-License-Identifier: Apache-2.0
"""Smoke test of benchmarks/cvode_host.c, the C host that integrates the ME FMU with
SUNDIALS CVODE (the peer of the benchmark's "C host" row).

Expected numbers and their sources: the in-process model, ``Damper.simulate`` at rtol
1e-8 (the core's own RODAS4, an integrator independent of CVODE), at the same 1 ms
output points.  Skips without a C compiler, FMPy or SUNDIALS (libsundials-dev).
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fmpy")
sys.path.insert(0, str(Path(__file__).parent))
from damperlab import fmu
from damperlab.model import Damper
from fmu_drivers import Opened, build_cvode_host, c_cvode, sine, sundials_flags

ROOT = Path(__file__).resolve().parent.parent

pytestmark = [
    pytest.mark.skipif(not (shutil.which("cc") or shutil.which("gcc")), reason="no C compiler"),
    pytest.mark.skipif(sundials_flags() is None, reason="SUNDIALS CVODE (libsundials-dev) not installed"),
]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The damper, its FMI 2 FMU opened by FMPy, and the compiled host."""
    td = tmp_path_factory.mktemp("cvode_host")
    d = Damper.load(ROOT / "dampers" / "damper_a.toml")
    op = Opened(fmu.export(d, td / "a.fmu", fmi_version=2))
    return d, op, build_cvode_host(td / "cvode_host", fmu.fmi_headers())


@pytest.mark.parametrize("jac", ["fd", "dd"])
def test_cvode_host_matches_in_process_model(built, jac):
    d, op, exe = built
    # 10 ms of 8 mm @ 30 Hz (0.3 periods), rtol 1e-6, force at each 1 ms point
    t, F, g = c_cvode(exe, op, 1e-6, jac=jac, periods=0.3)
    assert np.allclose(t, np.arange(1, 11) * 1e-3, rtol=0, atol=1e-12)
    xf, vf, _ = sine(8e-3, 30.0)
    tr = np.concatenate([[0.0], t])
    Fr = d.simulate(tr, xf(tr), vf(tr), rtol=1e-8, atol_bar=1e-5).F[1:]
    # measured: max |dF| 0.147 N (fd), 0.124 N (dd) of a 2860 N peak (5.2e-5, 4.3e-5)
    assert np.abs(F - Fr).max() < 2e-4 * np.abs(Fr).max()
    # the Jacobian came from where it was asked: difference quotients cost extra model
    # evaluations inside CVODE's linear solver, directional derivatives none
    assert g["jac"] >= 1
    assert (g["rhs_fd_jac"] > 0) == (jac == "fd")
