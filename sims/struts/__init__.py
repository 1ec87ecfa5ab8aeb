"""Strut models and their registry: from strut condition to MuJoCo joints, and from the ageing
process's PI to strut condition.

Every module that needs to know *how* struts are modelled asks the registry::

    from hislo.sims.struts import get_strut_model
    model = get_strut_model("hydropneumatic")
    states = model.state(pi, loss_shock)  # the one link from ageing to struts

A new model is one file implementing :class:`~.base.StrutModel` plus one line in
:data:`STRUT_MODELS`; a model with parameters (a :class:`~.base.StrutParams` section) also
gets that section in ``TruckConfig`` and ``configs/truck.yaml`` (docs/architecture.md). This
package imports nothing from :mod:`hislo.sims.truck`: the truck builds on the struts.
"""

from __future__ import annotations

from hislo.sims.struts.base import (
    STRUT_NAMES,
    StrutJoint,
    StrutLoads,
    StrutModel,
    StrutParams,
    StrutVariant,
)
from hislo.sims.struts.hydropneumatic import (
    HydropneumaticStrut,
    HydropneumaticStrutModel,
    StrutCondition,
)
from hislo.sims.struts.linear import LinearStrutModel, StrutParameters, one_to_one

STRUT_MODELS: dict[str, StrutModel] = {
    "linear": LinearStrutModel(),
    "hydropneumatic": HydropneumaticStrutModel(),
}
"""The registered strut models, by name."""

DEFAULT_STRUT_MODEL = "hydropneumatic"
"""The strut model of a truck config that names none (``TruckConfig``, the environments and
the ``hislo`` truck commands alike)."""


def strut_model_names() -> tuple[str, ...]:
    """Names of the registered strut models."""
    return tuple(STRUT_MODELS)


def get_strut_model(name: str) -> StrutModel:
    """The registered strut model ``name``.

    :param name: a key of :data:`STRUT_MODELS`.
    :raises ValueError: naming the known models.
    """
    try:
        return STRUT_MODELS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown strut model {name!r}; known: {', '.join(STRUT_MODELS)}"
        ) from None


__all__ = [
    "DEFAULT_STRUT_MODEL",
    "STRUT_MODELS",
    "STRUT_NAMES",
    "HydropneumaticStrut",
    "StrutCondition",
    "StrutJoint",
    "StrutLoads",
    "StrutModel",
    "StrutParameters",
    "StrutParams",
    "StrutVariant",
    "get_strut_model",
    "one_to_one",
    "strut_model_names",
]
