"""What every kind of ``hislo loop`` means by an effect.

An effect has a name (as the report names it), the parameters it adds to the declared model, a
way to extend the current model and fit the extension on the fit part, and the evidence for it
(the BIC change and the kind's extra test, see :mod:`.criteria`). Each kind keeps its effects in
one candidate list (:func:`.series_effects.named_effects`, :func:`.runs.candidate_effects`,
:func:`.log.candidate_effects`): a new effect is one class there plus one entry in that list.

Which named effects apply to a covariate is read from its column name, once for every kind.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

ContextT = TypeVar("ContextT", contravariant=True)
ModelT = TypeVar("ModelT")

# Column names, split at underscores: ``gas_temp_k`` is a temperature, ``payload_t`` a load.
# One word list for every kind: the union of the lists series and runs had (only series had
# ``theta`` and ``w``). No table in the tests or docs has a column with either word, so no result
# there moved; a runs table with a ``w`` or ``theta`` column now gets the named candidate too.
TEMPERATURE_COLUMN = re.compile(r"(^|_)(t|temp|temperature|theta)(_|$)", re.IGNORECASE)
PAYLOAD_COLUMN = re.compile(r"(^|_)(load|payload|mass|weight|w)(_|$)", re.IGNORECASE)
AGE_COLUMN = re.compile(r"(^|_)(age|age_y|years|hours|age_h)(_|$)", re.IGNORECASE)


@dataclass
class Extension(Generic[ModelT]):
    """The current model extended by one effect and fitted on the fit part, with the evidence.

    :param name: the effect's name in the report (a generic search names the terms it found).
    :param parameters: names of the parameters the effect adds.
    :param model: the extended model, in the kind's own type.
    :param delta_bic: BIC change against the current model on the fit part (negative: better).
    :param admitted: whether the evidence passes the kind's thresholds (:mod:`.criteria`).
    :param evidence: the evidence as the report states it.
    :param values: the fitted values of the added parameters.
    """

    name: str
    parameters: tuple[str, ...]
    model: ModelT
    delta_bic: float
    admitted: bool
    evidence: str
    values: dict[str, float]


class Effect(Protocol[ContextT, ModelT]):
    """A candidate effect of one loop kind; ``ContextT`` is what the kind fits against (data,
    fit part, current model), ``ModelT`` the kind's model type."""

    @property
    def name(self) -> str:
        """The effect's name in the report (``generic`` for a search that names its terms)."""
        ...

    @property
    def parameters(self) -> tuple[str, ...]:
        """Names of the parameters the effect adds (empty for a search, until it has run)."""
        ...

    def extend(self, context: ContextT) -> Extension[ModelT] | None:
        """The current model extended by this effect, fitted on the fit part, with its evidence.

        :param context: the data, the fit part and the current model.
        :return: the extension, or None when the effect does not apply (no suitable column,
            too few points, already in the model, nothing found by a search).
        """
        ...


def effect_entry(
    name: str, evidence: str, params: dict[str, float], ci95: dict[str, list[float]]
) -> dict[str, Any]:
    """An added effect as every kind's report lists it.

    :param name: the effect's name.
    :param evidence: the evidence it was admitted on.
    :param params: its parameters' final values.
    :param ci95: 95 % intervals of those that have one.
    """
    return {"name": name, "evidence": evidence, "params": params, "ci95": ci95}
