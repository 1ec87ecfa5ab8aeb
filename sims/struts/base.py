"""What every strut model shares: strut names and order, nominal values, joint properties, and
the :class:`StrutModel` protocol that the registry (:mod:`hislo.sims.struts`) holds.

Each strut is a slide joint between the frame and its wheel; ``q`` is compression (m) from the
design position of a new strut under the empty truck. MuJoCo 4 takes polynomial stiffness and
damping on a joint, ``-(k1 w + k2 w^2 + k3 w^3)`` with ``w = q - springref`` and
``-(c1 v + c2 v |v|)``, so every model stays callback-free (and usable with ``mujoco.rollout``).

The struts are the layer below the truck: nothing here imports :mod:`hislo.sims.truck`. A
model's parameters are its own (a :class:`StrutParams` section, in its file); the truck config
holds that section under the name the model declares (:attr:`StrutModel.params_section`) and
hands it to :meth:`StrutModel.context`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, TypeAlias

import numpy as np
from pydantic import ConfigDict

from hislo.sims.io import ConfigModel

STRUT_NAMES: tuple[str, ...] = ("front_left", "front_right", "rear_left", "rear_right")
"""Strut order used by every array with a strut axis."""

# CAT 793D nominal strut parameters (source Table 6.1).
K_FRONT_N_PER_M = 1.327e7
K_REAR_N_PER_M = 1.927e7
C_FRONT_N_S_PER_M = 1.224e6
C_REAR_N_S_PER_M = 1.596e6

NOMINAL_K_N_PER_M = np.array([K_FRONT_N_PER_M, K_FRONT_N_PER_M, K_REAR_N_PER_M, K_REAR_N_PER_M])
NOMINAL_C_N_S_PER_M = np.array(
    [C_FRONT_N_S_PER_M, C_FRONT_N_S_PER_M, C_REAR_N_S_PER_M, C_REAR_N_S_PER_M]
)


@dataclass(frozen=True)
class StrutJoint:
    """MuJoCo properties of one strut joint."""

    stiffness: tuple[float, float, float]
    damping: tuple[float, float]
    springref: float
    range_m: tuple[float, float] | None = None
    limit_stiffness_n_per_m: float = 0.0
    limit_damping_n_s_per_m: float = 0.0
    static_q_m: float = 0.0
    """Where the strut carries its expected static load: the equilibrium solver starts here."""

    def force_n(self, q: np.ndarray | float) -> np.ndarray:
        """Spring force (compression positive) at joint position ``q``."""
        w = np.asarray(q) - self.springref
        k1, k2, k3 = self.stiffness
        return k1 * w + k2 * w**2 + k3 * w**3

    def rate_n_per_m(self, q: np.ndarray | float) -> np.ndarray:
        """Spring rate dF/dq at joint position ``q``."""
        w = np.asarray(q) - self.springref
        k1, k2, k3 = self.stiffness
        return k1 + 2 * k2 * w + 3 * k3 * w**2


@dataclass(frozen=True)
class StrutLoads:
    """Static loads a truck puts on its struts, N per strut in :data:`STRUT_NAMES` order.

    :param design_load_n: empty truck, new struts: what the struts are designed for.
    :param expansion_load_n: the middle of a HISLO event's load range (where nonlinear springs
        are expanded).
    """

    design_load_n: np.ndarray
    expansion_load_n: np.ndarray


@dataclass(frozen=True)
class FirstAxis:
    """What a strut model may declare of its :meth:`StrutModel.state`, so that the seat table
    is read along lines (a compiled loop per step instead of the model's numpy calls): the
    first state axis is ``clip(pi + shock_gain * loss_shock, low, high)``, and the other axes
    depend on the shock loss alone. ``tests/test_step_loops.py`` holds every registered model
    that declares one to its :meth:`~StrutModel.state`, bit for bit.

    :param shock_gain: weight of the shock loss in the first axis (0: PI alone).
    :param low: lowest first-axis value (-inf: none).
    :param high: highest first-axis value (inf: none).
    """

    shock_gain: float
    low: float = -np.inf
    high: float = np.inf


class StrutParams(ConfigModel):
    """Base of a strut model's parameter section in the truck config (validated at load,
    frozen, unknown keys refused), e.g. :class:`~.hydropneumatic.HydropneumaticStrut`."""

    model_config = ConfigDict(extra="forbid", frozen=True)


StrutVariant: TypeAlias = object
"""What one run's four struts are, in their strut model's own terms (its :meth:`StrutModel.variant`,
e.g. :class:`~.linear.StrutParameters` or :class:`~.hydropneumatic.StrutCondition`). Only the
model that made a variant reads it: :meth:`StrutModel.joints` refuses another model's."""


class StrutModel(Protocol):
    """One way of turning strut condition into MuJoCo joints, and PI into strut condition.

    The *variant* is what one run's four struts are (:data:`StrutVariant`); the *state* is a
    truck-level row of numbers (all four struts alike) that the seat-metric surrogate tabulates
    and that the ageing process drives through :meth:`state`.
    """

    name: str
    """Registry key, e.g. ``"linear"``."""
    params_section: str | None
    """Name of the truck config's section that holds this model's :class:`StrutParams` (e.g.
    ``"hydropneumatic"``), which :meth:`context` receives; None: the model has no parameters."""
    state_axes: tuple[str, ...]
    """Names (with units) of the columns of a state row."""
    variant_fields: tuple[str, ...]
    """Per-strut fields of a variant, as in a struts YAML file."""
    seat_trend: str
    """One sentence: how the seat vibration moves as these struts age, and why (for reports)."""
    first_axis: FirstAxis | None
    """How :meth:`state` depends on PI, where it has that form (None: the seat metrics are
    read state by state)."""

    def state(self, pi: np.ndarray, loss_shock: np.ndarray | float) -> np.ndarray:
        """The one link from ageing to struts: truck-level PI (and shock loss) -> state rows
        ``(n, len(state_axes))``."""
        ...

    def variant(self, state_row: np.ndarray) -> StrutVariant:
        """Four struts alike in the condition of one state row."""
        ...

    def variant_from_fields(self, values: dict[str, np.ndarray]) -> StrutVariant:
        """A variant from per-strut arrays of :attr:`variant_fields` (raises ``ValueError``)."""
        ...

    def new_variant(self) -> StrutVariant:
        """Four new struts."""
        ...

    def context(self, params: Any, loads: StrutLoads) -> Any:
        """What :meth:`joints` needs of one truck, prepared once per truck.

        :param params: this model's parameter section of the truck config (the section named
            :attr:`params_section`; None where that is None).
        :param loads: the truck's static strut loads.
        """
        ...

    def joints(self, variant: StrutVariant, context: Any) -> list[StrutJoint]:
        """MuJoCo properties of the four struts of ``variant`` (raises ``ValueError`` for a
        variant of another model)."""
        ...

    def table_nodes(self) -> tuple[np.ndarray, ...]:
        """Nodes per state axis of the default seat-metric table (inside them no strut reaches
        an end stop, so the response is smooth)."""
        ...

    def columns(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """Per-hour table columns of state rows (e.g. k and c of each strut), for ``hislo life``."""
        ...
