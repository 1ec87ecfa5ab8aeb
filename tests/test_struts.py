"""PI -> strut parameters (the source's one-to-one mapping); the strut models' layer."""

from __future__ import annotations

import ast

import numpy as np
import pytest

from hislo.sims.struts.linear import NOMINAL_C_N_S_PER_M, NOMINAL_K_N_PER_M, STRUT_NAMES, one_to_one
from tests.conftest import REPO


def test_one_to_one_lowers_k_and_raises_c_by_the_same_percentage() -> None:
    s = one_to_one(np.array([0.9]))
    np.testing.assert_allclose(s.k_n_per_m, 0.9 * NOMINAL_K_N_PER_M)
    np.testing.assert_allclose(s.c_n_s_per_m, 1.1 * NOMINAL_C_N_S_PER_M)


def test_per_strut_pi_maps_each_strut() -> None:
    pi = np.array([[1.0, 0.9, 0.8, 0.7]])
    s = one_to_one(pi)
    assert s.k_n_per_m.shape == (1, 4)
    np.testing.assert_allclose(s.k_n_per_m[0] / NOMINAL_K_N_PER_M, pi[0])
    assert one_to_one(1.0).by_name()["rear_left"] == (1.927e7, 1.596e6)
    assert tuple(one_to_one(1.0).by_name()) == STRUT_NAMES


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.6, np.nan])
def test_pi_outside_range_is_rejected(bad) -> None:
    with pytest.raises(ValueError, match="PI must lie in"):
        one_to_one(np.array([bad]))


def test_struts_import_nothing_from_the_truck() -> None:
    """The struts are the layer below the truck: no import of ``hislo.sims.truck`` anywhere in
    ``sims/struts/`` (in functions and under TYPE_CHECKING included)."""
    for path in sorted((REPO / "sims" / "struts").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            assert not [n for n in names if n.startswith("hislo.sims.truck")], path.name


def test_each_strut_model_gets_its_own_parameter_section() -> None:
    from hislo.sims.struts import DEFAULT_STRUT_MODEL, STRUT_MODELS, StrutParams
    from hislo.sims.truck.config import TruckConfig

    assert TruckConfig().strut_model == DEFAULT_STRUT_MODEL
    for name, model in STRUT_MODELS.items():
        config = TruckConfig(strut_model=name)
        params = config.strut_params()
        if model.params_section is None:
            assert params is None
        else:
            assert isinstance(params, StrutParams)
            assert params is getattr(config, model.params_section)
