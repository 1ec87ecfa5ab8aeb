"""Every keyword argument of the strut-maintenance environments, defined and validated once.

:class:`EnvConfig` is what ``gym.make("hislo.envs:hislo/StrutMaintenance-v0", **kwargs)``, the
vector environments, the batched core, ``configs/env.yaml``, the cost scenarios, ``train.py``'s
``env_kwargs`` and the ``hislo`` commands read. Each field carries its unit and a one-line
meaning; the env docstrings' argument tables (:func:`arguments_table`) and ``configs/env.yaml``
(:func:`defaults_yaml`, ``python -m hislo.envs.config``) are generated from them.

A bad key or value is refused by name, one line per problem (:meth:`EnvConfig.from_kwargs`):
a YAML ``true`` is not a number of hours, nor ``"yes"`` a flag.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from numbers import Real
from typing import Annotated, Any, ClassVar

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from hislo.envs.ids import Framing
from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.ageing.process import HOURS_PER_YEAR, STRUT_LIFE_H
from hislo.sims.maintenance import EXPOSURE_METRICS, PHYSICS, Costs, ExposureMetric, Physics
from hislo.sims.struts import DEFAULT_STRUT_MODEL, get_strut_model, strut_model_names
from hislo.sims.truck.config import TruckConfig

SHIFT_ONLY = frozenset({"decision_hours"})
"""Arguments of ``hislo/StrutMaintenance-v0`` only (the interval env takes ``observe_trend`` to
say why it does not apply there)."""
INTERVAL_ONLY = frozenset({"sm_intervals_h", "cm_delay_h", "rebuild_pi"})
"""Arguments of ``hislo/StrutMaintenanceInterval-v0`` only."""


# -- what a value may be ----------------------------------------------------------------------
def _real(value: Any, name: str, kind: str) -> float:
    """``value`` as a float, or a ``ValueError`` naming ``name``: a number, not a flag or text."""
    import numpy as np

    if isinstance(value, bool | np.bool_) or not isinstance(value, Real):
        raise ValueError(f"`{name}` must be {kind}, got {value!r}")
    try:
        return float(value)
    except OverflowError:  # an int of hundreds of digits (YAML reads one as it is)
        raise ValueError(
            f"`{name}` must be {kind} in float range, got one of {len(str(value))} digits"
        ) from None


def _whole_number(value: Any, info: ValidationInfo) -> int:
    name = str(info.field_name)
    if not _real(value, name, "a whole number").is_integer():  # NaN and inf are not
        raise ValueError(f"`{name}` must be a whole number, got {value!r}")
    return int(value)


def _number(value: Any, info: ValidationInfo) -> float:
    return _real(value, str(info.field_name), "a number")


def _flag(value: Any, info: ValidationInfo) -> bool:
    import numpy as np

    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"`{info.field_name}` must be true or false, got {value!r}")
    return bool(value)


def _finite_non_negative(value: float, info: ValidationInfo) -> float:
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"`{info.field_name}` must be a finite number >= 0, got {value}")
    return value


def _one_of(choices: tuple[str, ...]) -> Any:
    def check(value: Any, info: ValidationInfo) -> Any:
        if not isinstance(value, str) or value not in choices:
            names = " or ".join(repr(c) for c in choices)
            if len(choices) > 2:
                names = "one of " + ", ".join(choices)
            raise ValueError(f"`{info.field_name}` must be {names}, got {value!r}")
        return value

    return check


WholeNumber = Annotated[int, BeforeValidator(_whole_number)]
Number = Annotated[float, BeforeValidator(_number)]
NonNegative = Annotated[float, BeforeValidator(_number), AfterValidator(_finite_non_negative)]
Flag = Annotated[bool, BeforeValidator(_flag)]


class EnvConfig(BaseModel):
    """The settings of one strut-maintenance environment (either framing); see the env
    docstrings for what each does to a step. Build it with :meth:`from_kwargs`."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    FRAMINGS: ClassVar[tuple[str, ...]] = ("shift", "interval")

    framing: Framing = Field(
        "shift", description="set by the env id: one decision per shift, or per SM interval"
    )
    decision_hours: WholeNumber = Field(
        8, description="working hours per step: one shift per decision epoch"
    )
    sm_intervals_h: tuple[int, ...] = Field(
        (20, 30, 40, 60, 80), description="the SM intervals to choose from, working hours"
    )
    cm_delay_h: WholeNumber = Field(12, description="working hours from a shock to its CM")
    rebuild_pi: Number = Field(
        0.55, description="rebuild when the worst strut's PI falls below this"
    )
    horizon_h: WholeNumber = Field(
        STRUT_LIFE_H,
        description="episode length, working hours (34,650: the 7-year strut life, "
        "330 days x 15 h x 7)",
    )
    strut_model: str = Field(
        DEFAULT_STRUT_MODEL,
        description="a registered strut model: hydropneumatic, or linear (the source's one-to-one "
        "PI -> k, c, whose seat RMS falls with age: docs/truck.md)",
    )
    physics: Physics = Field(
        "surrogate",
        description="seat metrics from the response table, or exact: MuJoCo every working hour "
        "(about 20 ms each)",
    )
    observe_pi: Flag = Field(
        False, description="add the true PI of the worst strut to the observation"
    )
    observe_trend: Flag = Field(
        False,
        description="per-shift env: append the oldest pending shock's age and the mean seat RMS "
        "since the last service, kept from the observations (memory, no new information)",
    )
    rms_noise_m_s2: NonNegative = Field(
        0.05, description="seat RMS sensor noise, standard deviation, m/s²"
    )
    w_wbv: NonNegative = Field(
        0.02,
        description="reward per unit of exposure (rms: per m/s² x HISLO event; 1,000 events at "
        "3 m/s² = -60)",
    )
    exposure_metric: ExposureMetric = Field(
        "rms",
        description="what the exposure term sums: rms (the source's metric) or aw of each HISLO "
        "event, or per operator day a8_excess or vdv_excess above the EU action value",
    )
    background_aw_m_s2: NonNegative = Field(
        0.0, description="haul-road aw between HISLO events, in the daily A(8) and VDV, m/s²"
    )
    cost_scale: Number = Field(1000.0, description="money (US$) per reward unit")
    pi_floor: Number = Field(
        0.5,
        description="a strut fails below this PI (the episode ends; a fleet's truck is rebuilt)",
    )
    start_age_max_h: WholeNumber = Field(
        0,
        description="> 0: each reset without age_h starts at an age drawn from 0..this working "
        "hours (training coverage of late life; evaluate with 0)",
    )
    costs: Costs = Field(
        default_factory=Costs, description="money and downtime of maintenance and failure"
    )
    ageing: AgeingConfig = Field(
        default_factory=AgeingConfig, description="the strut ageing process (configs/ageing.yaml)"
    )
    truck: TruckConfig = Field(
        default_factory=TruckConfig, description="the truck and its HISLO load (configs/truck.yaml)"
    )

    # -- fields ----------------------------------------------------------------------------------
    @field_validator("framing", mode="before")
    @classmethod
    def _framing(cls, value: Any) -> Any:
        if value not in cls.FRAMINGS:
            raise ValueError(
                f"`framing` must be {' or '.join(map(repr, cls.FRAMINGS))}, got {value!r}"
            )
        return value

    @field_validator("decision_hours")
    @classmethod
    def _decision_hours(cls, value: int) -> int:
        if value < 1:
            raise ValueError(
                f"`decision_hours` must be a positive integer, got {value}. Use 8 for one shift."
            )
        return value

    @field_validator("sm_intervals_h", mode="before")
    @classmethod
    def _sm_intervals(cls, value: Any) -> tuple[int, ...]:
        intervals: tuple[Any, ...] = tuple(value)
        if not intervals:
            raise ValueError("`sm_intervals_h` is empty; give at least one interval, e.g. (40,)")
        if any(
            isinstance(i, bool) or not isinstance(i, Real) or not float(i).is_integer() or i < 1
            for i in intervals
        ):
            raise ValueError(f"`sm_intervals_h` must be positive whole hours, got {intervals}")
        return tuple(int(i) for i in intervals)

    @field_validator("cm_delay_h")
    @classmethod
    def _cm_delay(cls, value: int) -> int:
        if value < 0:
            raise ValueError(f"`cm_delay_h` must be a whole number >= 0, got {value}")
        return value

    @field_validator("horizon_h")
    @classmethod
    def _horizon(cls, value: int) -> int:
        if value < 1:
            raise ValueError(
                f"`horizon_h` must be a positive whole number of hours, got {value}. "
                f"Use {STRUT_LIFE_H} for a 7-year strut life."
            )
        return value

    @field_validator("strut_model", mode="before")
    @classmethod
    def _strut_model(cls, value: Any) -> Any:
        try:
            get_strut_model(value)
        except ValueError as e:
            raise ValueError(f"`strut_model`: {e}") from e
        return value

    _physics = field_validator("physics", mode="before")(_one_of(PHYSICS))
    _exposure = field_validator("exposure_metric", mode="before")(_one_of(EXPOSURE_METRICS))

    @field_validator("cost_scale")
    @classmethod
    def _cost_scale(cls, value: float) -> float:
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"`cost_scale` must be a finite number > 0, got {value}")
        return value

    @field_validator("pi_floor")
    @classmethod
    def _pi_floor(cls, value: float) -> float:
        if not 0 < value < 1:
            raise ValueError(f"`pi_floor` must lie in (0, 1), got {value}")
        return value

    @field_validator("costs", "ageing", "truck", mode="before")
    @classmethod
    def _defaults_for_none(cls, value: Any) -> Any:
        return {} if value is None else value

    # -- between fields --------------------------------------------------------------------------
    @model_validator(mode="before")
    @classmethod
    def _truck_takes_the_strut_model(cls, data: Any) -> Any:
        """The env's ``strut_model`` is the truck's: one place says it."""
        if not isinstance(data, dict):
            return data
        strut = data.get("strut_model", cls.model_fields["strut_model"].default)
        truck = data.get("truck")
        if truck is None:
            truck = {}
        if isinstance(truck, TruckConfig):
            named = truck.strut_model if "strut_model" in truck.model_fields_set else None
        elif isinstance(truck, Mapping):
            named = truck.get("strut_model")
        else:
            return data  # the field's own check names it
        if named is not None and named != strut:
            raise ValueError(
                f"`truck.strut_model` is {named!r} but `strut_model` is {strut!r}: the env's "
                "`strut_model` sets the truck's; give it there alone"
            )
        if strut not in strut_model_names():
            return data  # `strut_model` names its own problem
        if isinstance(truck, TruckConfig):
            truck = truck.model_copy(update={"strut_model": strut})
        else:
            truck = {**truck, "strut_model": strut}
        return {**data, "truck": truck}

    @model_validator(mode="after")
    def _ranges_between_fields(self) -> EnvConfig:
        if not 0 <= self.start_age_max_h < self.horizon_h:
            raise ValueError(
                f"`start_age_max_h` must be a whole number of hours in [0, horizon_h), got "
                f"{self.start_age_max_h}"
            )
        if self.framing == "interval" and not self.pi_floor < self.rebuild_pi < 1:
            raise ValueError(
                f"`rebuild_pi` must lie between pi_floor ({self.pi_floor}) and 1, got "
                f"{self.rebuild_pi}"
            )
        if self.observe_trend and self.framing != "shift":
            raise ValueError(
                "`observe_trend` applies to the per-shift framing (hislo/StrutMaintenance-v0): "
                "every interval-env decision follows an SM"
            )
        return self

    # -- building and reading --------------------------------------------------------------------
    @classmethod
    def argument_names(cls, framing: Framing) -> frozenset[str]:
        """The keyword arguments an env of ``framing`` takes."""
        other = INTERVAL_ONLY if framing == "shift" else SHIFT_ONLY
        return frozenset(cls.model_fields) - {"framing"} - other

    @classmethod
    def from_kwargs(
        cls,
        kwargs: Mapping[str, Any] | None = None,
        framing: Framing = "shift",
        env: str = "env_kwargs",
        also_known: Iterable[str] = (),
    ) -> EnvConfig:
        """The config of an env of ``framing`` with keyword arguments ``kwargs``.

        :param env: what took the arguments, for the message (e.g. the env's class name).
        :param also_known: arguments the caller takes itself (listed as known in the message).
        :raises ValueError: one line per unknown key or bad value, each naming it.
        """
        given = dict(kwargs or {})
        known = cls.argument_names(framing) | set(also_known)
        unknown = sorted(str(k) for k in set(given) - known)
        if unknown:
            listed = ", ".join(sorted(known))
            raise ValueError(f"{env}: unknown argument(s) {', '.join(unknown)}; known: {listed}")
        try:
            return cls.model_validate({**given, "framing": framing})
        except ValidationError as e:
            raise ValueError(problems(e)) from e

    @property
    def observe_season(self) -> bool:
        """Whether the observation ends with the season's entries: the ageing has a seasonal
        covariate that changes it (``ageing.covariate``)."""
        cov = self.ageing.covariate
        return cov is not None and cov.active

    def kwargs(self) -> dict[str, Any]:
        """The keyword arguments that build this config again (its framing's, plain values)."""
        names = self.argument_names(self.framing)
        return {k: v for k, v in self.model_dump(mode="python").items() if k in names}


FLEET_ONLY = frozenset(
    {
        "n_trucks",
        "n_bays",
        "workshop_hours_per_day",
        "trucks_required",
        "shortfall_cost_per_h",
        "n_priorities",
    }
)
"""Arguments of ``hislo/FleetMaintenance-v0`` beyond the per-shift env's."""


class FleetConfig(EnvConfig):
    """The settings of ``hislo/FleetMaintenance-v0``: a fleet of per-shift trucks (every
    argument of ``hislo/StrutMaintenance-v0``, for each truck) sharing a workshop, against a
    production plan. ``horizon_h`` is the fleet's episode, ``start_age_max_h`` spreads the
    trucks' ages at its start."""

    FRAMINGS: ClassVar[tuple[str, ...]] = ("fleet",)

    framing: Framing = Field("fleet", description="set by the env id: the fleet")
    n_trucks: WholeNumber = Field(16, description="trucks in the fleet")
    n_bays: WholeNumber = Field(1, description="service bays in the workshop")
    workshop_hours_per_day: Number = Field(
        16.0,
        description="hours a day the bays work (the trucks work 15): 16, two mechanics' shifts; "
        "24 around the clock",
    )
    trucks_required: WholeNumber | None = Field(
        None,
        description="the production plan: trucks hauling every working hour (None: the mean "
        "number hauling under fixed-sm-40, rounded down, measured for the fleet's shape)",
    )
    shortfall_cost_per_h: NonNegative = Field(
        1000.0,
        description="$ per truck-hour below the plan: haulage the plan needs and no truck "
        "moves (an assumption of the right order)",
    )
    n_priorities: WholeNumber = Field(
        2, description="priority levels a truck's request may take (a higher one is served first)"
    )
    horizon_h: WholeNumber = Field(
        HOURS_PER_YEAR, description="episode length, working hours of the fleet (4,950: a year)"
    )
    start_age_max_h: WholeNumber = Field(
        STRUT_LIFE_H - 1,
        description="each truck starts at an age drawn from 0..this working hours (aged under "
        "the 40-hour schedule first): a mixed fleet over the strut life",
    )

    @field_validator("n_trucks", "n_bays", "n_priorities")
    @classmethod
    def _at_least_one(cls, value: int, info: ValidationInfo) -> int:
        if value < 1:
            raise ValueError(f"`{info.field_name}` must be a whole number >= 1, got {value}")
        return value

    @model_validator(mode="before")
    @classmethod
    def _no_remaining_hours_charge(cls, data: Any) -> Any:
        """A failed truck's lost hours are priced as shortfall, not per remaining hour."""
        if not isinstance(data, dict):
            return data
        costs = data.get("costs") or {}
        if isinstance(costs, Mapping):
            given = costs.get("failure_cost_per_remaining_h", 0.0)
            if given not in (0, 0.0):
                raise ValueError(
                    "`costs.failure_cost_per_remaining_h`: a failed truck of the fleet is "
                    "rebuilt and returns, and its lost hours count as shortfall; give 0 or "
                    "leave it out"
                )
            data = {**data, "costs": {**costs, "failure_cost_per_remaining_h": 0.0}}
        return data

    @field_validator("workshop_hours_per_day")
    @classmethod
    def _workshop_hours(cls, value: float) -> float:
        if not 0 < value <= 24:
            raise ValueError(f"`workshop_hours_per_day` must lie in (0, 24], got {value}")
        return value

    @model_validator(mode="after")
    def _ranges_between_fields(self) -> FleetConfig:
        if not 0 <= self.start_age_max_h < STRUT_LIFE_H:
            raise ValueError(
                f"`start_age_max_h` must be a whole number of hours in [0, {STRUT_LIFE_H}), got "
                f"{self.start_age_max_h}"
            )
        if self.trucks_required is not None and not 0 <= self.trucks_required <= self.n_trucks:
            raise ValueError(
                f"`trucks_required` must lie in [0, n_trucks = {self.n_trucks}], got "
                f"{self.trucks_required}"
            )
        if self.costs.failure_cost_per_remaining_h != 0.0:
            raise ValueError("`costs.failure_cost_per_remaining_h` must be 0 in the fleet")
        return self

    @classmethod
    def argument_names(cls, framing: Framing = "fleet") -> frozenset[str]:
        """The keyword arguments the fleet env takes."""
        return EnvConfig.argument_names("shift") | FLEET_ONLY

    def truck_config(self) -> EnvConfig:
        """Each truck's per-shift settings: the strut life as its age scale and horizon (the
        fleet keeps its own clock), no start-age draw (the fleet gives each its age)."""
        values = {
            k: v for k, v in self.model_dump(mode="python").items() if k in EnvConfig.model_fields
        }
        values |= {"framing": "shift", "horizon_h": STRUT_LIFE_H, "start_age_max_h": 0}
        return EnvConfig.model_validate(values)


def config_class(framing: Framing) -> type[EnvConfig]:
    """The config of an env of ``framing``."""
    return FleetConfig if framing == "fleet" else EnvConfig


def problems(err: ValidationError) -> str:
    """A validation error as one line per problem, each naming its key: a check of ours says
    it in its own words, pydantic's own ones get the key path and the value given."""
    lines = []
    for e in err.errors():
        loc = [str(p) for p in e["loc"]]
        where = f"`{loc[0]}`: " if loc else ""
        rest = f"{'.'.join(loc[1:])}: " if len(loc) > 1 else ""
        if e["type"] == "value_error":
            message = str(e["ctx"]["error"])
            lines.append(message if len(loc) < 2 and message.startswith("`") else where + message)
            continue
        given = e.get("input")
        shown = "" if isinstance(given, dict) else f" (got {given!r})"
        lines.append(f"{where}{rest}{e['msg']}{shown}")
    return "; ".join(lines)


# -- what is generated from the fields ----------------------------------------------------------
_TYPE_NAMES = {"costs": "dict", "ageing": "dict", "truck": "dict", "trucks_required": "int or None"}


def _type_name(model: type[EnvConfig], name: str) -> str:
    if name in _TYPE_NAMES:
        return _TYPE_NAMES[name]
    default = model.model_fields[name].default
    if isinstance(default, tuple):
        return "tuple[int, ...]"
    return type(default).__name__


def _default_text(model: type[EnvConfig], name: str) -> str:
    field = model.model_fields[name]
    if field.default_factory is not None:
        return "defaults"
    default = field.default
    return f'"{default}"' if isinstance(default, str) else repr(default)


def arguments_table(framing: Framing, render_mode: str | None = None) -> str:
    """The markdown table of an env's arguments (parameter, type, default, meaning).

    :param render_mode: what ``render_mode="rgb_array"`` draws (None: the env renders nothing).
    """
    model = config_class(framing)
    names = model.argument_names(framing)
    rows = [
        "| parameter | type | default | meaning |",
        "|---|---|---|---|",
        *(
            f"| {name} | {_type_name(model, name)} | {_default_text(model, name)} | "
            f"{model.model_fields[name].description} |"
            for name in model.model_fields
            if name in names
        ),
    ]
    if render_mode is not None:
        rows.append(f'| render_mode | str | None | "rgb_array": {render_mode} |')
    return "\n".join(rows)


_YAML_HEADER = """\
# Keyword arguments of hislo/StrutMaintenance-v0 (their defaults), for gym.make(..., **yaml) and
# for env_kwargs in configs/ppo.yaml. Money is in US dollars of a large surface mine; every cost
# and weight is an ASSUMPTION chosen to be of the right order, not data: re-weight offline from
# the step `info`, which carries every term. Generated from hislo.envs.config.EnvConfig:
# python -m hislo.envs.config > configs/env.yaml (tests/test_envs.py checks it).
"""
_COMMENT_COLUMN = 29


def _yaml_line(key: str, value: Any, comment: str | None, indent: str = "") -> list[str]:
    import textwrap

    import yaml

    text = yaml.safe_dump({key: value}, default_flow_style=True, width=1000).strip()
    line = indent + text.removeprefix("{").removesuffix("}")
    if not comment:
        return [line]
    start = max(len(line) + 1, _COMMENT_COLUMN)
    first, *more = textwrap.wrap(comment, 98 - start)
    rest = textwrap.wrap(" ".join(more), 98 - _COMMENT_COLUMN) if more else []
    return [f"{line:<{start - 1}} # {first}", *(" " * _COMMENT_COLUMN + "# " + p for p in rest)]


def defaults_yaml() -> str:
    """``configs/env.yaml``: the per-shift env's arguments at their defaults, each with its
    meaning (the ageing process and the truck have their own files)."""
    lines = [_YAML_HEADER.rstrip("\n")]
    defaults = EnvConfig()
    for name, field in EnvConfig.model_fields.items():
        if name not in EnvConfig.argument_names("shift") or name in ("ageing", "truck"):
            continue
        if name == "costs":
            lines.append("costs:")
            for cost_name, cost_field in Costs.model_fields.items():
                value = getattr(defaults.costs, cost_name)
                lines += _yaml_line(cost_name, value, cost_field.description, indent="  ")
            continue
        lines += _yaml_line(name, getattr(defaults, name), field.description)
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(defaults_yaml(), end="")
