# SPDX-License-Identifier: Apache-2.0
"""Measured runs in MAT v5, MAT v7.3 (HDF5) and ASAM MDF 4 read like the CSV of the same data.

Each test writes a small run with the format's own library (scipy.io, h5py,
asammdf), reads it back through ``read_measurement`` and compares every
sample with the CSV of the same numbers (written by repr, so exact): the
expected values are the CSV reader's, an independent path through text.
"""

import numpy as np
import pytest
from scipy.io import savemat

from damperlab.errors import MeasurementError
from damperlab.io.measured import read_measurement

h5py = pytest.importorskip("h5py")
asammdf = pytest.importorskip("asammdf")


def _run(n_cycles=4, fs=1000.0, f=2.0, amp_mm=20.0):
    """A dissipating sine run: F = c v + k x (c > 0: the loop's area is positive)."""
    t = np.arange(int(n_cycles * fs / f) + 1) / fs
    x_mm = amp_mm * np.sin(2 * np.pi * f * t)
    v = 2 * np.pi * f * amp_mm * 1e-3 * np.cos(2 * np.pi * f * t)
    F = 1500.0 * v + 2.0 * x_mm - 50.0
    return t, x_mm, F


def _csv(path, t, x_mm, F, names=("time_s", "displacement_mm", "force_N")):
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        for row in zip(t, x_mm, F):
            fh.write(",".join(repr(float(v)) for v in row) + "\n")


def _mat73(path, cols):
    """A MATLAB v7.3 file: 512-byte user block, then HDF5; vectors stored 1 x N as MATLAB does."""
    with h5py.File(path, "w", userblock_size=512) as h:
        for k, v in cols.items():
            ds = h.create_dataset(k, data=np.asarray(v, float).reshape(1, -1))
            ds.attrs["MATLAB_class"] = np.bytes_("double")
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file, written by the damperlab tests".ljust(116, b" "))


def _mdf(path, t, x_mm, F):
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    mdf.append([Signal(x_mm, t, name="Displacement", unit="mm"), Signal(F, t, name="Force", unit="N")])
    mdf.save(str(path), overwrite=True)
    mdf.close()


def _same(a, b):
    for f in ("t", "x", "v", "a", "F"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    np.testing.assert_array_equal(a.valid, b.valid)


@pytest.fixture
def run_and_csv(tmp_path):
    t, x, F = _run()
    _csv(tmp_path / "run.csv", t, x, F)
    return (t, x, F), read_measurement(tmp_path / "run.csv")


def test_mat_v5_reads_like_csv(tmp_path, run_and_csv):
    (t, x, F), ref = run_and_csv
    savemat(tmp_path / "run.mat", {"time_s": t, "displacement_mm": x, "force_N": F, "note": "rig 3"})
    _same(read_measurement(tmp_path / "run.mat"), ref)


def test_mat_v73_reads_like_csv(tmp_path, run_and_csv):
    (t, x, F), ref = run_and_csv
    _mat73(tmp_path / "run.mat", {"time_s": t, "displacement_mm": x, "force_N": F})
    _same(read_measurement(tmp_path / "run.mat"), ref)


def test_mdf4_reads_like_csv(tmp_path, run_and_csv):
    (t, x, F), ref = run_and_csv
    _mdf(tmp_path / "run.mf4", t, x, F)
    _same(read_measurement(tmp_path / "run.mf4"), ref)


def test_column_mapping_and_units_apply_to_mat(tmp_path):
    """The same column rules: a mapped, negated force in kN, positions in m."""
    t, x, F = _run()
    _csv(tmp_path / "run.csv", t, x / 1000, -F / 1000, names=("Time", "Pos", "Load"))
    savemat(tmp_path / "run.mat", {"Time": t, "Pos": x / 1000, "Load": -F / 1000})
    cols = "time_s=Time,displacement_m=Pos,force_kN=-Load"
    _same(read_measurement(tmp_path / "run.mat", columns=cols), read_measurement(tmp_path / "run.csv", columns=cols))


@pytest.mark.parametrize("fmt", ["mat5", "mat73", "mdf"])
def test_bad_sample_names_sample_and_column(tmp_path, fmt):
    t, x, F = _run()
    F = F.copy()
    F[6] = np.nan
    if fmt == "mat5":
        p = tmp_path / "bad.mat"
        savemat(p, {"time_s": t, "displacement_mm": x, "force_N": F})
        col = "force_N"
    elif fmt == "mat73":
        p = tmp_path / "bad.mat"
        _mat73(p, {"time_s": t, "displacement_mm": x, "force_N": F})
        col = "force_N"
    else:
        p = tmp_path / "bad.mf4"
        _mdf(p, t, x, F)
        col = "Force (N)"
    with pytest.raises(MeasurementError) as e:
        read_measurement(p)
    assert (e.value.file, e.value.row, e.value.column) == (str(p), 7, col)
    assert "NaN" in e.value.reason


def test_unequal_lengths_and_missing_force_are_errors(tmp_path):
    t, x, F = _run()
    savemat(tmp_path / "a.mat", {"time_s": t, "displacement_mm": x, "force_N": F[:-5]})
    with pytest.raises(MeasurementError, match="same length"):
        read_measurement(tmp_path / "a.mat")
    savemat(tmp_path / "b.mat", {"time_s": t, "displacement_mm": x})
    with pytest.raises(MeasurementError, match="missing required force"):
        read_measurement(tmp_path / "b.mat")
    (tmp_path / "c.mat").write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(MeasurementError, match="cannot read MAT"):
        read_measurement(tmp_path / "c.mat")
    (tmp_path / "d.mf4").write_bytes(b"garbage" * 10)
    with pytest.raises(MeasurementError, match="cannot read MDF"):
        read_measurement(tmp_path / "d.mf4")
