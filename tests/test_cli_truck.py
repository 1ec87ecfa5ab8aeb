"""`hislo simulate` and `hislo life` end to end."""

from __future__ import annotations

import json

import pytest

from tests.test_cli import run


def test_simulate_writes_a_record_that_wbv_reads(tmp_path) -> None:
    out = tmp_path / "sim"
    args = ("--pi", "0.9", "--strut-model", "linear", "--out", str(out), "--json")
    report = json.loads(run("simulate", *args).stdout)
    assert set(report) >= {"rms_vertical", "rms_fore_aft", "aw_z", "aw_x", "vdv_z", "peak_vertical"}
    assert (out / "seat.png").exists() and (out / "metrics.json").exists()
    scored = json.loads(run("wbv", str(out / "seat.csv"), "--json").stdout)
    assert scored["z"]["aw"] == pytest.approx(report["aw_z"], rel=1e-3)
    assert scored["z"]["rms"] == pytest.approx(report["rms_vertical"], rel=0.02)


def test_simulate_hydropneumatic_struts_file(tmp_path) -> None:
    f = tmp_path / "struts.yaml"
    f.write_text(
        "\n".join(
            f"{n}: {{gas_mass_fraction: 0.8, oil_loss_m3: 0.0, orifice_wear: 0.1}}"
            for n in ("front_left", "front_right", "rear_left", "rear_right")
        )
    )
    report = json.loads(
        run("simulate", "--struts", str(f), "--strut-model", "hydropneumatic", "--json").stdout
    )
    assert report["rms_vertical"] > 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--pi", "1.7"), "outside (0, 1.5]"),
        (("--age-years", "9"), "beyond the configured strut life"),
        (("--strut-model", "leaf"), "invalid choice"),
    ],
)
def test_simulate_bad_values_exit_2(args, message) -> None:
    res = run("simulate", *args, check=False)
    assert res.returncode == 2 and message in res.stderr


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("front_left: {k_n_per_m: 1e7, c_n_s_per_m: 1e6}\n", "missing: front_right"),
        (
            "\n".join(
                f"{n}: {{k_n_per_m: 1e7, c_n_s_per_m: 1e6}}"
                for n in ("front_left", "front_right", "rear_left", "rear_right", "middle")
            ),
            "unknown: middle",
        ),
        (
            "\n".join(
                f"{n}: {{k_n_per_m: -1e7, c_n_s_per_m: 1e6}}"
                for n in ("front_left", "front_right", "rear_left", "rear_right")
            ),
            "finite and positive",
        ),
    ],
)
def test_simulate_bad_struts_file_exits_2(tmp_path, text, message) -> None:
    f = tmp_path / "struts.yaml"
    f.write_text(text)
    res = run("simulate", "--struts", str(f), "--strut-model", "linear", check=False)
    assert res.returncode == 2 and message in res.stderr


@pytest.mark.parametrize(
    ("yaml_text", "message"),
    [
        ("geometry: {sprung_mass_kg: -5}\n", "`geometry.sprung_mass_kg`"),
        ("load: {pass_mass_kg: 500000}\n", "`load.pass_mass_kg`"),
        ("load: {drop_height_m: 40}\n", "`load.drop_height_m`"),
        ("strut_model: leaf\n", "`strut_model`"),
        ("tyres: {k_front_n_per_m: 0}\n", "`tyres.k_front_n_per_m`"),
    ],
)
def test_bad_truck_config_exits_2(tmp_path, yaml_text, message) -> None:
    f = tmp_path / "truck.yaml"
    f.write_text(yaml_text)
    res = run("simulate", "--config", str(f), check=False)
    assert res.returncode == 2 and message in res.stderr


def test_life_writes_csv_json_png(tmp_path) -> None:
    out = tmp_path / "life"
    run("life", "--years", "0.1", "--strut-model", "linear", "--out", str(out))
    summary = json.loads((out / "life.json").read_text())
    assert summary["hours"] == 495 and not summary["exact"]
    header = (out / "life.csv").read_text().splitlines()[0]
    assert header.startswith("t_h,pi,") and "rms_vertical" in header and "k_rear_left" in header
    assert (out / "life.png").read_bytes()[:4] == b"\x89PNG"
