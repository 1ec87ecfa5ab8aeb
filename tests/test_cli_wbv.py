"""`hislo wbv` end to end: the formats it reads, its JSON, and every bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hislo.sims.wbv.accel_record import read_accel_record, write_accel_record
from tests.test_cli import run


def _record(tmp_path, fs=1000.0, seconds=12.0):
    t = np.arange(int(seconds * fs)) / fs
    az = 9.81 + 2.0 * np.exp(-0.4 * t) * np.sin(2 * np.pi * 2.5 * t)
    ax = 0.3 * np.sin(2 * np.pi * 1.1 * t)
    path = tmp_path / "seat.csv"
    write_accel_record(path, t, {"x": ax, "z": az})
    return path, t, ax, az


def test_wbv_json_and_out(tmp_path) -> None:
    path, *_ = _record(tmp_path)
    out = tmp_path / "out"
    report = json.loads(
        run(
            "wbv",
            str(path),
            "--exposure-hours",
            "6",
            "--window",
            "0:10",
            "--out",
            str(out),
            "--json",
        ).stdout
    )
    assert set(report) == {"x", "z", "a8", "vdv8"}
    for axis in ("x", "z"):
        assert report[axis]["axis"] == axis
        assert set(report[axis]) >= {"rms", "aw", "mtvv", "vdv", "crest_factor"}
    assert report["a8"]["value"] == pytest.approx(
        max(report["z"]["aw"] * (6 / 8) ** 0.5, 1.4 * report["x"]["aw"] * (6 / 8) ** 0.5)
    )
    assert json.loads((out / "wbv.json").read_text()) == report
    assert (out / "wbv.png").read_bytes()[:4] == b"\x89PNG"
    table = run("wbv", str(path), "--axis", "z", "--exposure-hours", "8").stdout
    assert "Wk" in table and "A(8)" in table and "caution zone" in table


def test_headerless_two_columns_with_fs(tmp_path) -> None:
    fs = 500.0
    az = np.sin(2 * np.pi * 4 * np.arange(int(5 * fs)) / fs)
    f = tmp_path / "raw.csv"
    np.savetxt(f, np.column_stack([np.arange(len(az)) / fs, az]), delimiter=",")
    rec = read_accel_record(f, fs_hz=fs)
    assert list(rec.axes) == ["z"] and rec.fs_hz == pytest.approx(fs)
    one = tmp_path / "one.csv"
    np.savetxt(one, az[:, None], delimiter=",")
    report = json.loads(run("wbv", str(one), "--fs", "500", "--json").stdout)
    assert set(report) == {"z"}


def test_simulate_format_round_trips(tmp_path) -> None:
    path, _, _, az = _record(tmp_path)
    rec = read_accel_record(path)
    np.testing.assert_allclose(rec.axes["z"], az, rtol=1e-8)
    assert rec.fs_hz == 1000.0


def _bad(tmp_path, text: str) -> str:
    f = tmp_path / "bad.csv"
    f.write_text(text)
    return str(f)


def _series(n: int, fs: float, col: str = "az", jitter_at: int | None = None) -> str:
    t = np.arange(n) / fs
    if jitter_at is not None:
        t[jitter_at:] += 0.3 / fs
    rows = "\n".join(f"{ti:.9f},{np.sin(ti):.6f}" for ti in t)
    return f"t_s,{col}\n{rows}\n"


@pytest.mark.parametrize(
    ("make", "args", "message"),
    [
        (lambda: "", (), "empty"),
        (lambda: "t_s,az\n", (), "no numeric data rows"),
        (lambda: "t_s,speed\n0,1\n0.001,2\n", (), "no acceleration column"),
        (lambda: "az\n" + "0.1\n" * 2000, (), "no t_s column; give the sampling rate with --fs"),
        (lambda: _series(2000, 1000.0, jitter_at=700), (), "line 702, column t_s"),
        (lambda: "t_s,az\n0,1\n0.001,1\n0.001,1\n" + "0.5,1\n", (), "does not increase"),
        (lambda: _series(2000, 200.0), (), "below 400 Hz"),
        (lambda: _series(500, 1000.0), (), "at least 1 s is needed"),
        (
            lambda: _series(2000, 1000.0).replace(",0.001000\n", ",nan\n", 1),
            (),
            "line 3, column az",
        ),
        (lambda: _series(2000, 1000.0), ("--axis", "x"), "no ax column"),
        (lambda: _series(2000, 1000.0), ("--window", "0:5"), "ends after the record"),
        (lambda: _series(2000, 1000.0), ("--fs", "2000"), "disagrees with the t_s column"),
    ],
)
def test_bad_records_exit_2_naming_the_problem(tmp_path, make, args, message) -> None:
    path = _bad(tmp_path, make())
    out = tmp_path / "out"
    res = run("wbv", path, *args, "--out", str(out), check=False)
    assert res.returncode == 2, res.stderr
    assert message in res.stderr
    assert not out.exists()


def test_bad_window_argument_exits_2(tmp_path) -> None:
    path, *_ = _record(tmp_path)
    res = run("wbv", str(path), "--window", "5:2", check=False)
    assert res.returncode == 2 and "START < END" in res.stderr


def test_a_flat_record_has_no_ratios_to_aw(tmp_path) -> None:
    """No weighted vibration: crest factor and the MTVV and VDV ratios are undefined (null in
    JSON), and nothing says RMS alone is not enough."""
    t = np.arange(12_000) / 1000.0
    path = tmp_path / "flat.csv"
    write_accel_record(path, t, {"z": np.full_like(t, 9.81)})
    report = json.loads(run("wbv", str(path), "--json").stdout)["z"]
    assert report["aw"] == 0.0
    assert report["crest_factor"] is report["mtvv_ratio"] is report["vdv_ratio"] is None
    assert report["needs_additional_methods"] is False and report["reasons"] == []
