"""The MuJoCo truck: strut condition in, seat acceleration under HISLO out.

``truck.xml`` (beside this file) fixes the bodies, joints and names; :class:`Truck` fills in the
numbers from a :class:`~hislo.sims.truck.config.TruckConfig` with PyMJCF, sets the struts of each
run, solves the static equilibrium, and simulates. :class:`TruckPhysics` is the dm_control
``Physics`` with domain getters, for building, inspecting and rendering; batches of runs go
through ``mujoco.rollout`` on raw ``MjModel`` copies (one per strut variant, multithreaded).

One HISLO event: :mod:`.hislo_load` gives the bed force (the actuator's control), the struts come
from the truck's strut model (:mod:`hislo.sims.struts`), the seat acceleration goes to
:mod:`hislo.sims.wbv` for its metrics.
"""

from __future__ import annotations

import copy
import functools
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (Mesa EGL); set before dm_control

import mujoco
from dm_control import mjcf
from scipy import optimize

from hislo.sims.errors import NoStaticEquilibriumError, SimulationDivergedError
from hislo.sims.struts import StrutJoint, StrutLoads, StrutModel, StrutVariant, get_strut_model
from hislo.sims.struts.base import NOMINAL_K_N_PER_M, STRUT_NAMES
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.hislo_load import G_M_S2, bed_force_n, simulated_payload_kg
from hislo.sims.wbv import iso2631 as wbv

MODEL_XML = Path(__file__).with_name("truck.xml")
_GRAVITY = np.array([0.0, 0.0, G_M_S2])
_ROLLOUT_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS  # what mujoco.rollout starts runs from
TRUCKS_PER_MODEL = 4
"""HISLO events stepped side by side in one MuJoCo model: that many copies of the truck, which
do not touch (contacts are off), in one ``MjModel`` (:class:`TruckBlock`). MuJoCo's work per
step is per body and per degree of freedom, but each step also has a fixed cost (the pipeline's
stages, the rollout's bookkeeping), which the copies share: measured on 2 threads, 4 copies
step an event in about 0.7x the time of one (docs/benchmarks.md)."""


class TruckPhysics(mjcf.Physics):
    """dm_control ``Physics`` of the truck, with getters named after the domain."""

    def seat_accel(self) -> np.ndarray:
        """Seat centre-of-mass acceleration in world axes, gravity removed (x, y, z), m/s^2."""
        return np.array(self.named.data.sensordata["seat_accel"]) - _GRAVITY

    def strut_stroke(self, strut: str) -> float:
        """Compression of one strut from its design position, m."""
        return float(self.named.data.qpos[f"strut_{strut}"][0])

    def bed_load(self) -> float:
        """Net downward force of the HISLO load on the bed, N."""
        return float(self.named.data.ctrl["hislo"][0])

    def tyre_deflection(self, corner: str) -> float:
        """Compression of one tyre from its free radius, m."""
        return float(
            self.named.model.tendon_lengthspring[f"tyre_{corner}"][0]
            - self.named.data.ten_length[f"tyre_{corner}"]
        )


@dataclass
class SeatResponse:
    """Seat acceleration of one or more HISLO events (world axes, gravity removed).

    ``accel`` is (n_runs, n_steps, 3) in m/s^2 (x fore-aft, y lateral, z vertical); ``stroke``
    is (n_runs, n_steps, 4) strut compression in m; ``t_s`` (n_steps,) from the first pass.
    """

    t_s: np.ndarray
    accel: np.ndarray
    stroke: np.ndarray
    fs_hz: float
    diverged: np.ndarray
    """(n_runs,) bool: runs where MuJoCo met a bad state (their record is not the truck's
    response, and scoring them raises)."""

    def _refuse_diverged(self, runs: np.ndarray) -> None:
        """Raise for the runs among ``runs`` (indices) that diverged."""
        bad = runs[self.diverged[runs]]
        if len(bad):
            raise SimulationDivergedError(bad.tolist(), 1.0 / self.fs_hz)

    def metrics(self, run: int = 0, window_s: float | None = None) -> dict[str, float]:
        """The source's and ISO 2631-1's seat metrics of one run (see :func:`seat_metrics`).

        :raises SimulationDivergedError: if the run diverged.
        """
        self._refuse_diverged(np.array([run]))
        return seat_metrics(self.accel[run], self.fs_hz, window_s)

    def all_metrics(self, window_s: float | None = None) -> dict[str, np.ndarray]:
        """Every run's metrics at once, one array per metric (see :func:`batch_seat_metrics`).

        :raises SimulationDivergedError: if a run diverged, naming every one that did.
        """
        self._refuse_diverged(np.arange(len(self.accel)))
        return batch_seat_metrics(self.accel, self.fs_hz, window_s)


def diverged_runs(clock_s: np.ndarray) -> np.ndarray:
    """Per run of a rollout's ``clock`` sensor record (runs, steps): did MuJoCo meet a bad
    state? It resets the run to time 0, and ``mujoco.rollout`` stops the run at that warning
    and repeats its last sample to the end, so the clock stops advancing (a reset at the first
    step leaves it at 0 throughout: the test is ``<= 0``, not ``< 0``)."""
    return np.asarray((np.diff(clock_s, axis=1) <= 0).any(axis=1))


def batch_seat_metrics(
    accel: np.ndarray, fs_hz: float, window_s: float | None = None
) -> dict[str, np.ndarray]:
    """Seat metrics of many events: the source's unweighted RMS and the ISO 2631-1 values.

    :param accel: (runs, n, 3) seat acceleration, m/s^2, from the start of the first pass.
    :param fs_hz: sampling rate.
    :param window_s: length of the metric window from the start (default the whole record);
        the weighting filters run over the whole record first.
    :return: ``rms_vertical, rms_fore_aft`` (unweighted, the source's), ``aw_z, aw_x``,
        ``vdv_z, vdv_x``, ``mtvv_z``, ``crest_factor_z``, ``peak_vertical, peak_fore_aft``,
        each an array over runs.
    """
    n = accel.shape[1] if window_s is None else min(accel.shape[1], int(round(window_s * fs_hz)))
    wz = wbv.frequency_weight(accel[:, :, 2], fs_hz, "Wk")[:, :n]
    wx = wbv.frequency_weight(accel[:, :, 0], fs_hz, "Wd")[:, :n]
    seg = accel[:, :n]

    def rms(x: np.ndarray) -> np.ndarray:
        return np.sqrt(np.mean(np.square(x), axis=-1))

    aw_z = rms(wz)
    return {
        "rms_vertical": rms(seg[:, :, 2]),
        "rms_fore_aft": rms(seg[:, :, 0]),
        "aw_z": aw_z,
        "aw_x": rms(wx),
        "vdv_z": wbv.vdv_along(wz, fs_hz),
        "vdv_x": wbv.vdv_along(wx, fs_hz),
        "mtvv_z": wbv.running_rms(wz, fs_hz).max(axis=-1),
        "crest_factor_z": np.max(np.abs(wz), axis=-1) / aw_z,
        "peak_vertical": np.max(np.abs(seg[:, :, 2]), axis=-1),
        "peak_fore_aft": np.max(np.abs(seg[:, :, 0]), axis=-1),
    }


def seat_metrics(
    accel: np.ndarray, fs_hz: float, window_s: float | None = None
) -> dict[str, float]:
    """:func:`batch_seat_metrics` of one event, ``accel`` (n, 3), as floats."""
    return {k: float(v[0]) for k, v in batch_seat_metrics(accel[None], fs_hz, window_s).items()}


def physics_only(root: mjcf.RootElement) -> mjcf.RootElement:
    """``root`` without its geoms, lights and cameras: the model that rollouts step.

    Contacts are disabled and every inertia is given (``inertiafromgeom="false"``), so the geoms
    take no part in the dynamics, yet MuJoCo still places each one every step (about a tenth of
    a step's cost). Without them the seat acceleration is the same bit for bit
    (``test_physics_only_model_steps_bit_for_bit``).
    """
    for kind in ("geom", "light", "camera"):
        for element in root.find_all(kind):
            element.remove()
    return root


@dataclass
class EventBatch:
    """HISLO events ready to step: a model copy per event and its state at static equilibrium.

    ``initial_state`` is (events, nstate), MuJoCo's full physics state. ``blocks``, when set,
    holds the same events laid side by side in models of several trucks each, which
    :meth:`Truck.roll_out` steps instead.
    """

    models: list[mujoco.MjModel]
    initial_state: np.ndarray
    blocks: EventBlocks | None = None


@dataclass
class EventBlocks:
    """Events in models of ``K`` trucks each (:class:`TruckBlock`): event ``b * K + k`` is
    truck ``k`` of model ``b``; the last model's spare trucks repeat its last event.

    ``initial_state`` is (models, nstate) of the block model.
    """

    models: list[mujoco.MjModel]
    initial_state: np.ndarray
    n_events: int


def _could_couple(model: mujoco.MjModel, limits_allowed: Sequence[int]) -> bool:
    """Whether copies of ``model`` side by side could meet in the constraint solver (or share
    state) other than through the limits of joints ``limits_allowed``."""
    others = np.ones(model.njnt, dtype=bool)
    others[list(limits_allowed)] = False
    return bool(
        not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
        or model.neq
        or model.jnt_limited[others].any()
        or model.tendon_limited.any()
        or model.dof_frictionloss.any()
        or model.tendon_frictionloss.any()
        or model.na
        or model.nmocap
    )


@dataclass
class TruckBlock:
    """``K`` copies of the physics-only truck side by side in one model, truck ``k``'s names
    prefixed ``t{k}_``: its qpos, qvel and sensors are one copy's, ``k``-th in the block's.

    Only the struts' joint limits can make constraints (:meth:`build` checks it): while no strut
    of a block is at its limit, MuJoCo has no constraint to solve and each copy steps exactly as
    the truck alone, bit for bit (``test_trucks_side_by_side_step_as_each_alone_bit_for_bit``).
    A constraint's solve is not guaranteed to be each copy's own (at 8 copies, with MuJoCo's
    sparse Jacobian, the bottoming truck's result differs), and MuJoCo resets a whole ``MjData``
    when one state goes bad, so :meth:`Truck.roll_out` steps the events of a block where a strut
    reached its limit, or where MuJoCo met a bad state (its clock stopped), again, each alone.
    """

    model: mujoco.MjModel
    n_trucks: int
    nq: int
    nv: int
    nsensordata: int

    @staticmethod
    def build(xml: str, single: mujoco.MjModel, n_trucks: int) -> TruckBlock | None:
        """The block of ``n_trucks`` copies of the truck ``xml`` (compiled: ``single``), or None
        where copies could meet in the constraint solver other than by a strut's limit, or where
        the block's layout is not the copies' one after the other (events then step alone)."""
        struts = [single.joint(f"strut_{c}").id for c in STRUT_NAMES]
        if _could_couple(single, limits_allowed=struts):
            return None
        spec = mujoco.MjSpec.from_string(xml)  # the options, compiler and defaults of one truck
        for element in (*spec.worldbody.bodies, *spec.worldbody.sites, *spec.worldbody.frames):
            spec.delete(element)
        for element in (*spec.tendons, *spec.actuators, *spec.sensors):
            spec.delete(element)
        for k in range(n_trucks):
            frame = spec.worldbody.add_frame()
            spec.attach(mujoco.MjSpec.from_string(xml), prefix=f"t{k}_", frame=frame)
        model = spec.compile()
        same_options = all(
            np.array_equal(getattr(model.opt, f), getattr(single.opt, f))
            for f in ("timestep", "integrator", "disableflags", "enableflags", "gravity")
        )
        # The struts' limits are set per event, later: the compiled block has none yet.
        if not same_options or _could_couple(model, limits_allowed=[]):
            return None
        block = TruckBlock(model, n_trucks, single.nq, single.nv, single.nsensordata)
        # Truck k's joints, actuator and sensors must lie where the copy-after-copy layout puts
        # them, for the state and sensor slices of `compose` and `Truck._response`.
        for k in range(n_trucks):
            for j in range(single.njnt):
                jk = model.joint(f"t{k}_{single.joint(j).name}").id
                if (
                    model.jnt_qposadr[jk] != k * single.nq + single.jnt_qposadr[j]
                    or model.jnt_dofadr[jk] != k * single.nv + single.jnt_dofadr[j]
                ):
                    return None
            for i in range(single.nsensor):
                adr = model.sensor(f"t{k}_{single.sensor(i).name}").adr[0]
                if adr != k * single.nsensordata + single.sensor_adr[i]:
                    return None
            if model.actuator(f"t{k}_{single.actuator(0).name}").id != k or model.nu != n_trucks:
                return None
        return block

    def compose(
        self,
        data: mujoco.MjData,
        single: mujoco.MjModel,
        single_data: mujoco.MjData,
        single_states: Sequence[np.ndarray],
    ) -> np.ndarray:
        """The block's full physics state from its ``K`` trucks' own (all at the same time)."""
        mujoco.mj_resetData(self.model, data)
        nq, nv = self.nq, self.nv
        for k, state in enumerate(single_states):
            mujoco.mj_setState(single, single_data, state, _ROLLOUT_STATE)
            data.qpos[k * nq : (k + 1) * nq] = single_data.qpos
            data.qvel[k * nv : (k + 1) * nv] = single_data.qvel
        data.time = single_data.time
        state = np.empty(mujoco.mj_stateSize(self.model, _ROLLOUT_STATE))
        mujoco.mj_getState(self.model, data, state, _ROLLOUT_STATE)
        return state


class Truck:
    """The truck of one :class:`TruckConfig`, ready to simulate HISLO events.

    A truck reuses its model copies, scratch ``MjData`` and rollout buffers from batch to
    batch: use one truck from one thread, except as :class:`~hislo.sims.truck.engine.SerialEngine`
    does (one thread in :meth:`prepare` with one set of copies, while another is in
    :meth:`roll_out` on the other set; the two touch disjoint state). The Ray engine builds one
    truck per worker process.

    :param config: the truck, its load and strut model (default ``TruckConfig()``: its default
        strut model, :data:`~hislo.sims.struts.DEFAULT_STRUT_MODEL`).
    """

    def __init__(
        self, config: TruckConfig | None = None, trucks_per_model: int = TRUCKS_PER_MODEL
    ) -> None:
        if trucks_per_model < 1:
            raise ValueError(f"trucks_per_model must be at least 1, got {trucks_per_model}")
        self.config = config or TruckConfig()
        self.trucks_per_model = trucks_per_model
        """Events stepped side by side in one MuJoCo model (:data:`TRUCKS_PER_MODEL`)."""
        load = self.config.load
        self.duration_s = load.window_s
        self.payload_kg = simulated_payload_kg(load, self.duration_s)
        self._root = self._build_mjcf(self.payload_kg)
        self._physics = TruckPhysics.from_mjcf_model(self._root)
        self._sim_model = self._compile_sim_model(self.payload_kg)
        """The physics-only model (:func:`physics_only`) that :meth:`mj_model` copies."""
        self._model_pools: tuple[list[mujoco.MjModel], ...] = ([], [])
        self._block_pools: tuple[list[mujoco.MjModel], ...] = ([], [])
        self._scratch: dict[int, mujoco.MjData] = {}
        # Per number of actuators (trucks in a model): the bed force of every run of a batch
        # and rollout's sensor output, reused.
        self._buffers: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.dt_s = float(self._physics.model.opt.timestep)
        self.n_steps = int(round(self.duration_s / self.dt_s))
        self.t_s = np.arange(self.n_steps) * self.dt_s
        self.bed_force_n = bed_force_n(load, self.t_s, self.duration_s)
        base = self._physics.model.ptr
        # Static strut loads of the empty truck on springs of the nominal rates (Table 6.1),
        # whatever the strut model: what the struts are designed for (free lengths, gas charge).
        self.design_load_n = self._static_strut_loads(base, NOMINAL_K_N_PER_M, 0.0)
        # Nonlinear springs are expanded about the middle of this event's load range.
        mid_payload = load.initial_payload_kg + 0.5 * (self.payload_kg - load.initial_payload_kg)
        self.strut_loads = StrutLoads(
            design_load_n=self.design_load_n,
            expansion_load_n=self._static_strut_loads(base, NOMINAL_K_N_PER_M, mid_payload),
        )
        self.strut_model: StrutModel = get_strut_model(self.config.strut_model)
        self.strut_context = self.strut_model.context(self.config.strut_params(), self.strut_loads)
        """What this truck's strut model needs to build joints (e.g. its sized gas springs)."""

    # -- building ------------------------------------------------------------------------------
    def _build_mjcf(self, payload_kg: float) -> mjcf.RootElement:
        c = self.config
        g, cab, ty = c.geometry, c.cab, c.tyres
        root = mjcf.from_path(str(MODEL_XML))
        frame = root.find("body", "frame")
        frame.pos = [0.0, 0.0, g.cg_height_m]
        frame.inertial.mass = g.sprung_mass_kg
        frame.inertial.diaginertia = list(g.sprung_inertia_kg_m2)
        wheel_z = g.tyre_radius_m - g.cg_height_m
        for corner in STRUT_NAMES:
            front = corner.startswith("front")
            x = g.x_front_m if front else -g.x_rear_m
            y = (g.y_front_m if front else g.y_rear_m) * (1 if corner.endswith("left") else -1)
            wheel = root.find("body", f"wheel_{corner}")
            wheel.pos = [x, y, wheel_z]
            wheel.inertial.mass = g.unsprung_front_kg if front else g.unsprung_rear_kg
            root.find("site", f"ground_{corner}").pos = [x, y, 0.0]
            tyre = root.find("tendon", f"tyre_{corner}")
            tyre.stiffness = ty.k_front_n_per_m if front else ty.k_rear_n_per_m
            tyre.damping = ty.c_front_n_s_per_m if front else ty.c_rear_n_s_per_m
            tyre.springlength = g.tyre_radius_m
        landing = [c.load.landing_x_m, c.load.landing_y_m, 1.2]
        root.find("site", "bed_landing").pos = landing
        payload = root.find("body", "payload")
        payload.pos = landing
        payload.inertial.mass = max(payload_kg, 1.0)
        cab_body = root.find("body", "cab")
        cab_body.pos = list(cab.position_m)
        cab_body.inertial.mass = cab.mass_kg
        for joint, k, d in (
            ("cab_heave", cab.k_heave_n_per_m, cab.c_heave_n_s_per_m),
            ("cab_pitch", cab.k_pitch_n_m_per_rad, cab.c_pitch_n_m_s_per_rad),
            ("cab_roll", cab.k_roll_n_m_per_rad, cab.c_roll_n_m_s_per_rad),
        ):
            j = root.find("joint", joint)
            j.stiffness = k
            j.damping = d
        seat = root.find("body", "seat")
        seat.pos = [0.0, 0.0, cab.seat_height_m]
        seat.inertial.mass = cab.seat_mass_kg
        seat_joint = root.find("joint", "seat_heave")
        seat_joint.stiffness = cab.k_seat_n_per_m
        seat_joint.damping = cab.c_seat_n_s_per_m
        # The cab and seat springs carry their own weight at q = 0: preload them.
        seat_joint.springref = -cab.seat_mass_kg * G_M_S2 / cab.k_seat_n_per_m
        root.find("joint", "cab_heave").springref = (
            -(cab.mass_kg + cab.seat_mass_kg) * G_M_S2 / cab.k_heave_n_per_m
        )
        return root

    def _compile_sim_model(self, payload_kg: float) -> mujoco.MjModel:
        return mjcf.Physics.from_mjcf_model(physics_only(self._build_mjcf(payload_kg))).model.ptr

    def _scratch_data(self, model: mujoco.MjModel) -> mujoco.MjData:
        """A reset ``MjData`` for ``model``, reused (allocating one costs about 0.6 ms) for every
        model of the same structure (MuJoCo's ``signature``: copies and other payloads share it,
        the rendered model with its geoms does not)."""
        data = self._scratch.get(model.signature)
        if data is None:
            data = self._scratch[model.signature] = mujoco.MjData(model)
        else:
            mujoco.mj_resetData(model, data)
        return data

    @functools.cached_property
    def _block(self) -> TruckBlock | None:
        """The model of :attr:`trucks_per_model` trucks side by side, built on first use; None
        for one truck a model, or where the copies could interact (:meth:`TruckBlock.build`)."""
        if self.trucks_per_model == 1:
            return None
        xml = physics_only(self._build_mjcf(self.payload_kg)).to_xml_string()
        return TruckBlock.build(xml, self._sim_model, self.trucks_per_model)

    # -- struts --------------------------------------------------------------------------------
    def strut_joints(self, variant: StrutVariant) -> list[StrutJoint]:
        """MuJoCo properties of the four struts for a variant under this truck's strut model."""
        return self.strut_model.joints(variant, self.strut_context)

    @staticmethod
    def _apply_struts(model: mujoco.MjModel, joints: list[StrutJoint], prefix: str = "") -> None:
        """Set the four struts (of the truck whose names start with ``prefix``)."""
        for corner, sj in zip(STRUT_NAMES, joints, strict=True):
            j = model.joint(f"{prefix}strut_{corner}")
            jid, dof, qadr = j.id, int(model.jnt_dofadr[j.id]), int(model.jnt_qposadr[j.id])
            model.jnt_stiffness[jid] = sj.stiffness[0]
            model.jnt_stiffnesspoly[jid] = sj.stiffness[1:]
            model.dof_damping[dof] = sj.damping[0]
            model.dof_dampingpoly[dof, 0] = sj.damping[1]
            model.qpos_spring[qadr] = sj.springref
            if sj.range_m is not None:
                model.jnt_limited[jid] = 1
                model.jnt_range[jid] = sj.range_m
                model.jnt_solref[jid] = (-sj.limit_stiffness_n_per_m, -sj.limit_damping_n_s_per_m)
            else:
                model.jnt_limited[jid] = 0

    def mj_model(self, variant: StrutVariant, payload_kg: float | None = None) -> mujoco.MjModel:
        """A raw, physics-only ``MjModel`` with this variant's struts (a copy; the base is
        untouched)."""
        if payload_kg is None or payload_kg == self.payload_kg:
            model = copy.copy(self._sim_model)
        else:
            model = self._compile_sim_model(payload_kg)
        self._apply_struts(model, self.strut_joints(variant))
        return model

    def physics(self, variant: StrutVariant | None = None) -> TruckPhysics:
        """A dm_control ``Physics`` with this variant's struts (default: new ones), at static
        equilibrium."""
        physics = TruckPhysics.from_mjcf_model(self._root)
        joints = self.strut_joints(self.strut_model.new_variant() if variant is None else variant)
        self._apply_struts(physics.model.ptr, joints)
        state = self.initial_state(physics.model.ptr, joints)
        with physics.reset_context():
            mujoco.mj_setState(
                physics.model.ptr, physics.data.ptr, state, mujoco.mjtState.mjSTATE_FULLPHYSICS
            )
            physics.data.ctrl[:] = self.bed_force_n[0]
        physics.forward()  # derived quantities (qacc, sensors) of the restored state
        return physics

    # -- equilibrium ---------------------------------------------------------------------------
    @staticmethod
    def _solve_equilibrium(model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Positions where every generalised force balances, at rest, with the current ctrl.

        Bounded least squares from the current ``qpos`` (rotations within 0.3 rad, slides within
        their ranges or 1 m): an unbounded root finder can wander off to whole turns of pitch.
        """
        data.qvel[:] = 0.0
        lower = np.full(model.nq, -1.0)
        upper = np.full(model.nq, 1.0)
        for j in range(model.njnt):
            adr = model.jnt_qposadr[j]
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                lower[adr], upper[adr] = -0.3, 0.3
            if model.jnt_limited[j]:
                lower[adr], upper[adr] = model.jnt_range[j] + np.array([-0.05, 0.05])

        def residual(q: np.ndarray) -> np.ndarray:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            return np.asarray(data.qacc).copy()

        x0 = np.clip(np.array(data.qpos), lower + 1e-9, upper - 1e-9)
        # Fast path: Powell's hybrid method from the seed; it converges in a few dozen
        # evaluations when the seed is close. Otherwise the bounded solve.
        fast = optimize.root(residual, x0, method="hybr", tol=1e-12)
        if (
            fast.success
            and np.all(fast.x >= lower)
            and np.all(fast.x <= upper)
            and np.max(np.abs(residual(fast.x))) <= 1e-6
        ):
            sol = fast
        else:
            sol = optimize.least_squares(
                residual,
                x0,
                bounds=(lower, upper),
                xtol=1e-15,
                ftol=1e-15,
                gtol=1e-15,
                max_nfev=2000,
            )
        worst = float(np.max(np.abs(residual(sol.x))))
        if not worst <= 1e-6:  # a NaN residual fails too
            raise NoStaticEquilibriumError(worst, str(sol.message))
        data.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(model, data)

    def _static_strut_loads(
        self, base: mujoco.MjModel, k_n_per_m: np.ndarray, payload_kg: float
    ) -> np.ndarray:
        """Static loads of the four struts as springs of rates ``k_n_per_m`` (N/m, whole
        payload in the bed)."""
        model = (
            self._physics.model.ptr
            if payload_kg == self.payload_kg
            else (TruckPhysics.from_mjcf_model(self._build_mjcf(max(payload_kg, 1.0))).model.ptr)
        )
        model = copy.copy(model)
        k = np.asarray(k_n_per_m)
        zero = [StrutJoint((float(k[i]), 0.0, 0.0), (0.0, 0.0), 0.0) for i in range(4)]
        self._apply_struts(model, zero)
        data = mujoco.MjData(model)
        # The whole payload sits in the bed: no shovel holding force.
        data.ctrl[:] = 0.0
        self._solve_equilibrium(model, data)
        q = np.array(
            [data.qpos[model.jnt_qposadr[model.joint(f"strut_{c}").id]] for c in STRUT_NAMES]
        )
        return k * q

    def initial_state(
        self, model: mujoco.MjModel, joints: list[StrutJoint] | None = None
    ) -> np.ndarray:
        """Full physics state at static equilibrium before the first pass.

        :param joints: the struts in ``model``; their expected static strokes seed the solver
            (a sagged strut sits far from the design position).
        """
        data = self._scratch_data(model)
        data.ctrl[:] = self.bed_force_n[0]
        if joints is not None:
            q = np.array([j.static_q_m for j in joints])
            for corner, qi in zip(STRUT_NAMES, q, strict=True):
                data.qpos[model.jnt_qposadr[model.joint(f"strut_{corner}").id]] = qi
            # The frame drops by the struts' sag so the tyres keep their deflection.
            data.qpos[model.jnt_qposadr[model.joint("frame_heave").id]] = -float(q.mean())
        self._solve_equilibrium(model, data)
        spec = _ROLLOUT_STATE
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state, spec)
        return state

    # -- simulation ----------------------------------------------------------------------------
    def prepare(
        self,
        variants: Sequence[StrutVariant],
        edit: Callable[[int, mujoco.MjModel], None] | None = None,
        pool: int | None = None,
    ) -> EventBatch:
        """HISLO events ready to step: one model copy per variant, each at its equilibrium.

        :param variants: struts of this truck's strut model (e.g. ``StrutParameters`` for
            ``linear``, ``StrutCondition`` for ``hydropneumatic``), one per run.
        :param edit: ``edit(i, model)`` changes run i's model copy (e.g. its tyre or cab
            parameters) after its struts are set and before its equilibrium is solved, so runs
            of differently tuned trucks share one batch.
        :param pool: which of this truck's two sets of kept model copies to reuse (0 or 1,
            grown as needed; the batch holds them until stepped), or None for new copies.
            Without ``edit`` only: the struts are set anew and nothing else differs. Such a
            batch also lays its events side by side, :attr:`trucks_per_model` to a MuJoCo model
            (:class:`EventBlocks`), which :meth:`roll_out` steps instead.
        """
        if len(variants) == 0:
            raise ValueError("no strut variants to simulate")
        joints = [self.strut_joints(v) for v in variants]
        if edit is None and pool is not None:
            kept = self._model_pools[pool]
            while len(kept) < len(variants):
                kept.append(copy.copy(self._sim_model))
            models = kept[: len(variants)]
            for m, j in zip(models, joints, strict=True):
                self._apply_struts(m, j)
        else:
            models = [self.mj_model(v) for v in variants]
            for i, m in enumerate(models):
                if edit is not None:
                    edit(i, m)
        initial = []
        for run, (m, j) in enumerate(zip(models, joints, strict=True)):
            try:
                initial.append(self.initial_state(m, j))
            except NoStaticEquilibriumError as e:  # named by its place in the batch
                raise NoStaticEquilibriumError(e.worst_m_s2, e.solver, run) from e
        states = np.stack(initial)
        # Kept copies of unedited trucks step side by side, several to a model.
        block = self._block if edit is None and len(variants) > 1 else None
        if block is None or pool is None:
            return EventBatch(models, states)
        return EventBatch(models, states, self._lay_out(block, pool, joints, states))

    def _lay_out(
        self, block: TruckBlock, pool: int, joints: list[list[StrutJoint]], states: np.ndarray
    ) -> EventBlocks:
        """The events side by side in block models (kept copies of set ``pool``), K a model."""
        n, k_max = len(joints), block.n_trucks
        n_blocks = -(-n // k_max)
        kept = self._block_pools[pool]
        while len(kept) < n_blocks:
            kept.append(copy.copy(block.model))
        single_data = self._scratch_data(self._sim_model)
        block_data = self._scratch_data(block.model)
        block_states = []
        for b, model in enumerate(kept[:n_blocks]):
            events = [min(b * k_max + k, n - 1) for k in range(k_max)]  # spares: the last event
            for k, e in enumerate(events):
                self._apply_struts(model, joints[e], prefix=f"t{k}_")
            block_states.append(
                block.compose(block_data, self._sim_model, single_data, [states[e] for e in events])
            )
        return EventBlocks(kept[:n_blocks], np.stack(block_states), n)

    def roll_out(self, batch: EventBatch, nthread: int | None = None) -> SeatResponse:
        """Step a prepared batch with ``mujoco.rollout`` (which releases the GIL, so the next
        batch can be prepared meanwhile: :class:`~hislo.sims.truck.engine.SerialEngine`).

        Only the sensors are recorded, into a buffer the truck keeps for the next batch: the
        full state at every step, which the seat metrics do not need, would cost about 15 % of
        the stepping (``benchmarks/bench_truck.py``). A batch laid out side by side
        (:class:`EventBlocks`) steps its blocks; the events of a block where a strut reached its
        limit, or where MuJoCo met a bad state, step again alone, so every event's response is
        the one it has alone (and a diverged event is marked in ``diverged``).

        :param nthread: rollout threads (default: the CPUs available, at most one per run).
        """
        model = batch.models[0]
        # skip_checks turns MuJoCo's shape checks off (a mismatch would read past a buffer), so
        # the few that can fail are made here.
        if any(m.signature != model.signature for m in batch.models) or model.nu != 1:
            raise ValueError("a batch needs models of this truck's structure (one actuator)")
        if batch.initial_state.shape != (
            len(batch.models),
            mujoco.mj_stateSize(model, _ROLLOUT_STATE),
        ):
            raise ValueError(
                f"initial_state is {batch.initial_state.shape}, not one state per model"
            )
        if batch.blocks is None:
            return self._response(model, self._step(batch.models, batch.initial_state, nthread))
        blocks, block = batch.blocks, self._block
        if (
            block is None
            or any(m.signature != block.model.signature for m in blocks.models)
            or blocks.n_events != len(batch.models)
            or len(blocks.models) != -(-blocks.n_events // block.n_trucks)
            or blocks.initial_state.shape
            != (len(blocks.models), mujoco.mj_stateSize(block.model, _ROLLOUT_STATE))
        ):
            raise ValueError("the batch's blocks are not this truck's layout of its events")
        response = self._response(
            model,
            self._step(blocks.models, blocks.initial_state, nthread),
            block.n_trucks,
            blocks.n_events,
        )
        # Two things make a block's events other than each alone, and such a block steps again,
        # each event alone: MuJoCo resets a whole MjData when one state goes bad (a diverging
        # truck stops its neighbours: all of the block are marked diverged), and a strut at its
        # limit makes a constraint, whose solve is not each copy's own (at 8 copies the
        # bottoming truck's result differs).
        redo = response.diverged | self._at_limit(batch.models, response.stroke)
        first = np.flatnonzero(redo) // block.n_trucks * block.n_trucks
        again = np.unique((first[:, None] + np.arange(block.n_trucks)).ravel())
        again = again[again < blocks.n_events]
        if len(again):
            alone = self._response(
                model,
                self._step([batch.models[i] for i in again], batch.initial_state[again], nthread),
            )
            response.accel[again] = alone.accel
            response.stroke[again] = alone.stroke
            response.diverged[again] = alone.diverged
        return response

    def _step(
        self, models: list[mujoco.MjModel], initial_state: np.ndarray, nthread: int | None
    ) -> np.ndarray:
        """``mujoco.rollout`` of models of one structure from their states, recording the
        sensors alone: ``(len(models), n_steps, nsensordata)``, a view of a kept buffer."""
        from mujoco import rollout

        n, model = len(models), models[0]
        threads = nthread or min(n, os.cpu_count() or 1)
        control, sensors = self._buffers.get(model.nu, (np.empty((0,)), np.empty((0, 0, 0))))
        if control.shape[0] < n or sensors.shape[2] != model.nsensordata:
            shape = (max(n, control.shape[0]), self.n_steps, model.nu)
            control = np.ascontiguousarray(np.broadcast_to(self.bed_force_n[None, :, None], shape))
            sensors = np.empty((shape[0], self.n_steps, model.nsensordata))
            self._buffers[model.nu] = control, sensors
        sensordata = sensors[:n]
        # The shapes are right by construction, and skip_checks is what lets `state` be None
        # (not recorded); the chunk size is rollout's own default.
        datas = [mujoco.MjData(model) for _ in range(threads)]
        rollout.rollout(
            models,
            datas,
            np.ascontiguousarray(initial_state, dtype=np.float64),
            control[:n],
            nstep=self.n_steps,
            skip_checks=True,
            state=None,
            sensordata=sensordata,
            chunk_size=max(1, n // (threads * 10)),
        )
        return sensordata

    @staticmethod
    def _at_limit(models: list[mujoco.MjModel], stroke: np.ndarray) -> np.ndarray:
        """Per event (``stroke``: (events, steps, 4)): did a strut come within its margin of its
        range's end at a step's start, where MuJoCo makes limits and the stroke sensors read?
        (``<=`` where MuJoCo has ``<``: a touch counts.)"""
        joints = [models[0].joint(f"strut_{c}").id for c in STRUT_NAMES]
        limited = np.array([m.jnt_limited[joints] for m in models], dtype=bool)  # (events, 4)
        ranges = np.array([m.jnt_range[joints] for m in models])  # (events, 4, 2)
        margin = np.array([m.jnt_margin[joints] for m in models])
        # MuJoCo: a limit where `stroke - range[0] < margin` or `range[1] - stroke < margin`;
        # the smallest difference is the one of the smallest stroke (rounding is monotone).
        below = stroke.min(axis=1) - ranges[:, :, 0] <= margin
        above = ranges[:, :, 1] - stroke.max(axis=1) <= margin
        return (limited & (below | above)).any(axis=1)

    def simulate(
        self,
        variants: Sequence[StrutVariant],
        nthread: int | None = None,
        edit: Callable[[int, mujoco.MjModel], None] | None = None,
    ) -> SeatResponse:
        """Simulate one HISLO event per strut variant, batched with ``mujoco.rollout``
        (:meth:`prepare`, then :meth:`roll_out`).

        :param variants: struts of this truck's strut model (e.g. ``StrutParameters`` for
            ``linear``, ``StrutCondition`` for ``hydropneumatic``), one per run.
        :param nthread: rollout threads (default: the CPUs available, at most one per run).
        :param edit: see :meth:`prepare`.
        """
        return self.roll_out(self.prepare(variants, edit, pool=0), nthread)

    def _response(
        self, model: mujoco.MjModel, sensordata: np.ndarray, trucks: int = 1, n_events: int = 0
    ) -> SeatResponse:
        """The seat acceleration and strokes in rollout's sensor data of one-truck ``model``s,
        or (``trucks`` > 1) of blocks of that many copies, the first ``n_events`` runs; a run
        whose clock stopped met a bad state (``diverged``, all of a block; :func:`diverged_runs`).

        The clock and not MuJoCo's warnings: rollout clears an ``MjData``'s warnings at the
        start of each run it steps on it, so they tell of the last run of each thread alone."""
        n_models, n_steps, _ = sensordata.shape
        per_truck = sensordata.reshape(n_models, n_steps, trucks, model.nsensordata)
        reset = diverged_runs(per_truck[:, :, 0, int(model.sensor("clock").adr[0])])
        adr = int(model.sensor("seat_accel").adr[0])
        strokes = [int(model.sensor(f"stroke_{c}").adr[0]) for c in STRUT_NAMES]
        accel = np.empty((n_models, trucks, n_steps, 3))
        # Each strut's strokes contiguous in time (a reduction over time is then 20x faster).
        stroke = np.empty((n_models, trucks, len(strokes), n_steps))
        for k in range(trucks):
            np.subtract(per_truck[:, :, k, adr : adr + 3], _GRAVITY, out=accel[:, k])
            for c, a in enumerate(strokes):
                stroke[:, k, c] = per_truck[:, :, k, a]
        n = n_events or n_models * trucks
        return SeatResponse(
            t_s=self.t_s.copy(),
            accel=accel.reshape(-1, n_steps, 3)[:n],
            stroke=stroke.reshape(-1, len(strokes), n_steps)[:n].transpose(0, 2, 1),
            fs_hz=1.0 / self.dt_s,
            diverged=np.repeat(reset, trucks)[:n],
        )

    def simulate_stepwise(self, variant: StrutVariant) -> SeatResponse:
        """One event stepped through dm_control's ``Physics`` (slower; for inspection, tests)."""
        physics = self.physics(variant)
        accel = np.empty((self.n_steps, 3))
        stroke = np.empty((self.n_steps, 4))
        for k in range(self.n_steps):
            physics.data.ctrl[:] = self.bed_force_n[k]
            # Sensors are read at the start of the step, as rollout records them.
            physics.step()
            accel[k] = physics.seat_accel()
            stroke[k] = [physics.strut_stroke(c) for c in STRUT_NAMES]
        # dm_control's Physics raises on a bad state itself, so nothing here diverged.
        return SeatResponse(
            self.t_s.copy(), accel[None], stroke[None], 1.0 / self.dt_s, np.zeros(1, dtype=bool)
        )

    def render(
        self,
        variant: StrutVariant | None = None,
        at_s: float = 1.0,
        height: int = 480,
        width: int = 640,
    ) -> np.ndarray:
        """An ``rgb_array`` frame of the truck ``at_s`` seconds into the event (needs GL), with
        ``variant``'s struts (default: new ones)."""
        physics = self.physics(variant)
        for k in range(min(self.n_steps, int(round(at_s / self.dt_s)))):
            physics.data.ctrl[:] = self.bed_force_n[k]
            physics.step()
        return np.asarray(physics.render(height=height, width=width, camera_id="side"))


def describe(truck: Truck) -> dict[str, Any]:
    """Static facts of a truck for reports: loads, payload, step."""
    return {
        "design_strut_load_n": dict(zip(STRUT_NAMES, truck.design_load_n.tolist(), strict=True)),
        "payload_kg": truck.payload_kg,
        "timestep_s": truck.dt_s,
        "duration_s": truck.duration_s,
    }


def modes(truck: Truck, variant: StrutVariant | None = None) -> list[dict[str, Any]]:
    """Damped natural frequencies (Hz) and damping ratios of the truck about its equilibrium,
    with ``variant``'s struts (default: new ones).

    From the discrete-time transition matrix that ``mujoco.mjd_transitionFD`` linearises, each
    mode labelled by the joint with the largest kinetic-energy share. Overdamped modes (the
    wheel hop under the source's heavily damped struts) have no frequency and are left out.
    """
    model = truck.mj_model(truck.strut_model.new_variant() if variant is None else variant)
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.0
    truck._solve_equilibrium(model, data)
    nv = model.nv
    a = np.zeros((2 * nv, 2 * nv))
    mujoco.mjd_transitionFD(model, data, 1e-6, True, a, None, None, None)
    eigvals, eigvecs = np.linalg.eig(a)
    s = np.log(eigvals.astype(complex)) / model.opt.timestep
    mass = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, mass)
    out = []
    names = [model.joint(model.dof_jntid[i]).name for i in range(nv)]
    for lam, vec in zip(s, eigvecs.T, strict=True):
        if lam.imag <= 0:
            continue
        wn = abs(lam)
        share = np.abs(vec[:nv]) ** 2 * np.diag(mass)  # kinetic-energy share per joint
        out.append(
            {
                "joint": names[int(np.argmax(share))],
                "frequency_hz": lam.imag / (2 * np.pi),
                "damping_ratio": -lam.real / wn,
            }
        )
    return sorted(out, key=lambda m: m["frequency_hz"])
