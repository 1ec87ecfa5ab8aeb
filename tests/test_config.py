"""Configs validate at load: the shipped YAML equals the defaults, bad keys are named."""

from __future__ import annotations

import pytest

from hislo.sims.ageing.config import AgeingConfig, load_ageing_config
from hislo.sims.errors import HisloInputError
from tests.conftest import REPO


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flatten(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_shipped_ageing_yaml_is_the_default_calibration() -> None:
    shipped = _flatten(load_ageing_config(REPO / "configs" / "ageing.yaml").model_dump())
    default = _flatten(AgeingConfig().model_dump())
    assert shipped.keys() == default.keys()
    for key, value in default.items():
        if isinstance(value, float):
            assert shipped[key] == pytest.approx(value, rel=2e-4), key
        else:
            assert shipped[key] == value, key


@pytest.mark.parametrize(
    ("yaml_text", "message"),
    [
        ("shock_rate: 0.01\n", "`shock_rate`: Extra inputs are not permitted"),
        ("shock_rate_per_h: fast\n", "`shock_rate_per_h`: Input should be a valid number"),
        ("shock_rate_per_h: -1\n", "`shock_rate_per_h`"),
        ("b: {value: 0.9}\n", "`b.value` must exceed 1"),
        ("a: {value: 1e-7, dist: gamma}\n", "`a.dist`"),
        ("preset: magic\n", "unknown maintenance-quality preset 'magic'"),
        ("preset: as_bad_as_old\nsm: {mode: renew}\n", "either `preset` or `sm`"),
        ("- 1\n- 2\n", "expected a mapping"),
        ("a: [1\n", "not valid YAML"),
    ],
)
def test_bad_ageing_config_names_the_key(tmp_path, yaml_text, message) -> None:
    f = tmp_path / "ageing.yaml"
    f.write_text(yaml_text)
    with pytest.raises(HisloInputError) as err:
        load_ageing_config(f)
    assert str(f) in str(err.value)
    assert message in str(err.value)


def test_preset_expands_to_restorations() -> None:
    cfg = AgeingConfig.model_validate({"preset": "better_than_new"})
    assert cfg.sm.mode == "relative" and cfg.sm.amount.value == 1.5 and cfg.pi_max == 1.05


def test_shipped_truck_yaml_is_the_default_truck() -> None:
    from hislo.sims.truck.config import TruckConfig, load_truck_config

    shipped = _flatten(load_truck_config(REPO / "configs" / "truck.yaml").model_dump())
    default = _flatten(TruckConfig().model_dump())
    assert shipped == default
