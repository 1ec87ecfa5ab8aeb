"""Every parameter of the truck, the HISLO load and the strut models, validated at load.

The source gives the strut spring rates and damping coefficients (Table 6.1), the pass (100 t,
vertical, a "three-step" force), the seat metric and its results. Everything else is stated here
with where the value comes from; ``configs/truck.yaml`` repeats the defaults with the notes.

A strut model's parameters are its own, defined beside the model in ``sims/struts/`` (e.g.
:class:`~hislo.sims.struts.hydropneumatic.HydropneumaticStrut`); :class:`TruckConfig` holds
each such section as one field, named as the model's ``params_section``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ConfigDict, Field, PositiveFloat, field_validator, model_validator

from hislo.sims.io import ConfigModel, load_yaml_model
from hislo.sims.struts import DEFAULT_STRUT_MODEL, get_strut_model
from hislo.sims.struts.hydropneumatic import HydropneumaticStrut


class _Strict(ConfigModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TruckGeometry(_Strict):
    """Masses (kg), inertias (kg m^2) and positions (m, from the sprung centre of gravity)."""

    sprung_mass_kg: PositiveFloat = 125_000.0
    """Frame + dump bed + engine: a CAT 793D-class empty mass of about 165 t less the unsprung
    corners (2 x 5 t front, 2 x 8 t rear), the cab (4 t) and about 10 t of final drives and
    brakes carried on the rear axle (class values, assumption)."""
    sprung_inertia_kg_m2: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = (4.0e5, 1.6e6, 1.7e6)
    """Roll, pitch, yaw: a 12 m x 7.6 m x 4 m box of the sprung mass."""
    cg_height_m: PositiveFloat = 2.5
    x_front_m: PositiveFloat = 3.2
    """Front axle ahead of the sprung CG; with x_rear 5.9 m wheelbase (CAT 793D)."""
    x_rear_m: PositiveFloat = 2.7
    y_front_m: PositiveFloat = 2.6
    """Half track, front (CAT 793D front track about 5.2 m)."""
    y_rear_m: PositiveFloat = 2.3
    """Half track, rear (centre of the dual tyres)."""
    unsprung_front_kg: PositiveFloat = 5_000.0
    """One 40.00R57 wheel and tyre (about 4 t) plus spindle."""
    unsprung_rear_kg: PositiveFloat = 8_000.0
    """Half the rear axle housing with a dual tyre pair."""
    tyre_radius_m: PositiveFloat = 1.8
    """40.00R57: 3.6 m diameter."""


class TyreConfig(_Strict):
    """Tyre vertical stiffness and damping per corner (calibrated, docs/truck.md)."""

    k_front_n_per_m: PositiveFloat = 4.5e6
    """One 40.00R57 tyre: 4-5 MN/m at rated pressure (class value for giant radials)."""
    k_rear_n_per_m: PositiveFloat = 9.0e6
    """A dual pair."""
    c_front_n_s_per_m: float = Field(default=4.0e4, ge=0)
    c_rear_n_s_per_m: float = Field(default=8.0e4, ge=0)


class CabConfig(_Strict):
    """Cab on viscous-elastic mounts, seat on its suspension carrying the operator."""

    mass_kg: PositiveFloat = 4_000.0
    position_m: tuple[float, float, float] = (4.2, 2.0, 1.2)
    """Cab mount centre from the sprung CG: on the deck, left, above the front axle."""
    k_heave_n_per_m: PositiveFloat = 4.0e6
    c_heave_n_s_per_m: float = Field(default=6.0e4, ge=0)
    k_pitch_n_m_per_rad: PositiveFloat = 6.90e6
    """Calibrated (docs/truck.md): with the pitch damping it sets the fore-aft RMS."""
    c_pitch_n_m_s_per_rad: float = Field(default=8.04e4, ge=0)
    k_roll_n_m_per_rad: PositiveFloat = 1.5e6
    c_roll_n_m_s_per_rad: float = Field(default=2.0e4, ge=0)
    seat_height_m: PositiveFloat = 0.9
    seat_mass_kg: PositiveFloat = 130.0
    """Suspension seat top (about 50 kg) plus an operator's seated mass (about 80 kg)."""
    k_seat_n_per_m: PositiveFloat = 1.227e4
    """Calibrated: 1.55 Hz with the operator, a typical suspension-seat frequency."""
    c_seat_n_s_per_m: float = Field(default=464.0, ge=0)
    """Calibrated: damping ratio 0.06, lighter than real seats (0.2-0.4): the source's 3.29
    m/s^2 needs a lively seat (docs/truck.md)."""


class HisloLoad(_Strict):
    """One loading event: shovel passes falling into the bed.

    Each pass lands over ``dump_duration_s`` at a constant rate; the force on the bed is the
    weight of what has landed plus the momentum flux of the falling stream,
    ``(m / T) sqrt(2 g h)``. Three steps, as in the source: the stream's impact switches on, the
    landed weight ramps up, the impact switches off (each step smoothed over ``step_s`` with the
    cubic STEP that ADAMS uses). The pass mass is in the model from the start; the shovel holds
    what has not landed (an upward force), so the static loads change pass by pass.
    """

    pass_mass_kg: float = Field(default=100_000.0, gt=0, le=150_000)
    """The source's 100 metric-ton pass."""
    drop_height_m: float = Field(default=3.0, ge=0, le=10)
    """Dipper to bed: about 3 m for a large rope shovel loading a 793 (assumption)."""
    dump_duration_s: float = Field(default=0.583, gt=0.05, le=10)
    """How long the stream takes to leave the dipper: calibrated (the source gives none)."""
    step_s: float = Field(default=0.05, gt=0, le=1)
    n_passes: int = Field(default=2, ge=1, le=6)
    """The source simulated two passes."""
    pass_spacing_s: float = Field(default=30.0, gt=0)
    """A large rope shovel's swing cycle (assumption); passes after the window are not simulated."""
    landing_x_m: float = -0.403
    """Landing point ahead of the sprung CG (m): calibrated, 0.4 m behind it, inside the bed."""
    landing_y_m: float = 0.0
    initial_payload_kg: float = Field(default=0.0, ge=0, le=250_000)
    window_s: float = Field(default=10.0, gt=1.0, le=120)
    """The metric window after the first pass starts (the source: 10 s)."""

    @model_validator(mode="after")
    def _check(self) -> HisloLoad:
        if self.dump_duration_s + 2 * self.step_s > self.pass_spacing_s and self.n_passes > 1:
            raise ValueError(
                f"`pass_spacing_s` {self.pass_spacing_s} is shorter than a dump "
                f"({self.dump_duration_s} s): passes would overlap"
            )
        return self


class TruckConfig(_Strict):
    """The whole truck and its load; the struts' condition comes per run (from ageing)."""

    geometry: TruckGeometry = TruckGeometry()
    tyres: TyreConfig = TyreConfig()
    cab: CabConfig = CabConfig()
    load: HisloLoad = HisloLoad()
    hydropneumatic: HydropneumaticStrut = HydropneumaticStrut()
    """The ``hydropneumatic`` strut model's parameters (its ``params_section``)."""
    strut_model: str = DEFAULT_STRUT_MODEL
    """A name in the strut-model registry (:data:`hislo.sims.struts.STRUT_MODELS`)."""

    @field_validator("strut_model")
    @classmethod
    def _registered(cls, name: str) -> str:
        _params_section(name)
        return name

    def strut_params(self) -> Any:
        """This truck's strut model's parameter section (the field named by the model's
        ``params_section``; None for a model without parameters), as
        :meth:`~hislo.sims.struts.base.StrutModel.context` takes it."""
        section = _params_section(self.strut_model)
        return None if section is None else getattr(self, section)


def _params_section(strut_model: str) -> str | None:
    """The ``params_section`` of a registered strut model, checked to be a field of
    :class:`TruckConfig` (raises ``ValueError`` naming the known models, or the section)."""
    section = get_strut_model(strut_model).params_section
    if section is not None and section not in TruckConfig.model_fields:
        raise ValueError(
            f"strut model {strut_model!r} keeps its parameters in a `{section}` section, "
            "which TruckConfig has no field for"
        )
    return section


def load_truck_config(path: str | Path) -> TruckConfig:
    """Read and validate a truck YAML file (see ``configs/truck.yaml``)."""
    return load_yaml_model(path, TruckConfig)
