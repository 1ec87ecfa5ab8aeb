"""The MuJoCo truck: equilibrium, load, strut models, calibration, the 60 source runs."""

from __future__ import annotations

import numpy as np
import pytest
from tqdm import tqdm

from hislo.sims.struts.hydropneumatic import StrutCondition, gas_force_n, hydropneumatic_joints
from hislo.sims.struts.linear import (
    NOMINAL_C_N_S_PER_M,
    NOMINAL_STRUTS,
    StrutParameters,
    one_to_one,
)
from hislo.sims.truck.calibration import TARGETS, new_truck_scores
from hislo.sims.truck.config import HisloLoad, TruckConfig
from hislo.sims.truck.hislo_load import G_M_S2, adams_step, bed_force_n
from hislo.sims.truck.hislo_runs import read_hislo_runs
from hislo.sims.truck.model import Truck, modes
from tests.conftest import REPO

RUNS = REPO / "data" / "source" / "hislo-runs.csv"


@pytest.fixture(scope="module")
def truck() -> Truck:
    return Truck(TruckConfig(strut_model="linear"))


@pytest.fixture(scope="module")
def hydro() -> Truck:
    return Truck(TruckConfig(strut_model="hydropneumatic"))


def test_static_equilibrium_has_no_settling_transient(truck) -> None:
    physics = truck.physics(one_to_one(0.7))
    assert np.max(np.abs(physics.data.qacc)) < 1e-6
    # With the shovel still holding the passes, the first step starts at rest.
    physics.step()
    assert np.max(np.abs(physics.seat_accel())) < 1e-6


def test_struts_carry_the_sprung_weight(truck) -> None:
    g = truck.config.geometry
    sprung = g.sprung_mass_kg + truck.config.cab.mass_kg + truck.config.cab.seat_mass_kg
    # Within the small tilt of the sprung mass (the cab sits off-centre).
    assert truck.design_load_n.sum() == pytest.approx(sprung * G_M_S2, rel=1e-4)


def test_rollout_matches_dm_control_stepping(truck) -> None:
    variant = one_to_one(0.85)
    batch = truck.simulate([variant])
    stepped = truck.simulate_stepwise(variant)
    np.testing.assert_allclose(batch.accel, stepped.accel, atol=1e-9)


def test_physics_only_model_steps_bit_for_bit(hydro) -> None:
    """Rollouts step a model without geoms; the full model (the one rendered) gives the same
    seat acceleration bit for bit, also in a batch where a strut reaches its bump stop."""
    import mujoco
    from mujoco import rollout

    in_table = StrutCondition(np.full(4, 0.8), np.full(4, 0.001), np.full(4, 0.2))
    bottoming = StrutCondition(np.full(4, 0.2), np.full(4, 0.004), np.zeros(4))
    for variants in ([in_table, bottoming], [bottoming]):
        ours = hydro.simulate(variants).accel  # the second batch reuses the first's models
        full = []
        for v in variants:
            model = hydro.physics(v).model.ptr
            assert model.ngeom > 0
            full.append(model)
        states = np.stack(
            [
                hydro.initial_state(m, hydro.strut_joints(v))
                for m, v in zip(full, variants, strict=True)
            ]
        )
        control = np.broadcast_to(hydro.bed_force_n[None, :, None], (len(full), hydro.n_steps, 1))
        _, sensordata = rollout.rollout(
            full, [mujoco.MjData(full[0])], states, control.copy(), nstep=hydro.n_steps
        )
        np.testing.assert_array_equal(ours, hydro._response(full[0], sensordata).accel)
    # The bump stop is reached (a constraint row), so the limit path is compared too.
    model = hydro.mj_model(bottoming)
    data = mujoco.MjData(model)
    mujoco.mj_setState(
        model,
        data,
        hydro.initial_state(model, hydro.strut_joints(bottoming)),
        mujoco.mjtState.mjSTATE_FULLPHYSICS,
    )
    rows = 0
    for force in hydro.bed_force_n[:1500]:
        data.ctrl[:] = force
        mujoco.mj_step(model, data)
        rows = max(rows, data.nefc)
    assert rows > 0


@pytest.mark.parametrize(
    ("strut_model", "per_model"), [("linear", 4), ("hydropneumatic", 4), ("hydropneumatic", 8)]
)
def test_trucks_side_by_side_step_as_each_alone_bit_for_bit(
    strut_model, per_model, monkeypatch
) -> None:
    """Several trucks in one MuJoCo model (``trucks_per_model``) give each event the seat
    acceleration and strokes it has in a model of its own; a block where a strut reaches its
    bump stop (a constraint, whose solve is not each truck's own: at 8 a model the bottoming
    truck's result differs) steps again alone."""
    config = TruckConfig(strut_model=strut_model)
    blocks, alone = Truck(config, trucks_per_model=per_model), Truck(config, trucks_per_model=1)
    assert blocks._block is not None and alone._block is None
    rng = np.random.default_rng(3)
    if strut_model == "linear":
        variants = [one_to_one(p) for p in rng.uniform(0.3, 1.0, 7)]
    else:
        variants = [
            StrutCondition(np.full(4, g), np.full(4, 0.001), np.full(4, w))
            for g, w in zip(rng.uniform(0.5, 1.0, 6), rng.uniform(0.0, 0.5, 6), strict=True)
        ]
        variants.insert(5, StrutCondition(np.full(4, 0.2), np.full(4, 0.004), np.zeros(4)))
    stepped: list[tuple[int, int]] = []  # (models, trucks per model) of each rollout
    real_step = Truck._step

    def step(self, models, initial_state, nthread):  # type: ignore[no-untyped-def]
        stepped.append((len(models), models[0].nu))
        return real_step(self, models, initial_state, nthread)

    monkeypatch.setattr(Truck, "_step", step)
    ours = blocks.simulate(variants)  # 7 events: the last block with a spare truck
    theirs = alone.simulate(variants)
    np.testing.assert_array_equal(ours.accel, theirs.accel)
    np.testing.assert_array_equal(ours.stroke, theirs.stroke)
    at_limit = Truck._at_limit(alone.prepare(variants).models, theirs.stroke)
    n_blocks = -(-7 // per_model)
    if strut_model == "linear":
        assert not at_limit.any() and stepped[0] == (n_blocks, 4) and len(stepped) == 2
    else:  # the bottoming event (5) is at its stop: its block steps again alone
        assert at_limit.tolist() == [False] * 5 + [True, False]
        assert stepped[:2] == [(n_blocks, per_model), (7 - 5 // per_model * per_model, 1)]


def test_a_block_with_a_reset_run_steps_again_alone(hydro, monkeypatch) -> None:
    """MuJoCo resets a whole MjData when a state goes bad, so one diverging truck would reset
    its block's others: such a batch steps again, each event alone."""
    diverging = StrutCondition(np.full(4, 0.5), np.full(4, 0.05), np.zeros(4))
    fine = StrutCondition(np.full(4, 0.8), np.full(4, 0.001), np.full(4, 0.2))
    # Two blocks on one thread: the reset block is not the last one its MjData steps (rollout
    # clears the warnings of an MjData at each run's start, so they would not tell).
    variants = [diverging, *[fine] * 7]
    # Only the reset can send the block back here (the diverging strut also reaches its stop).
    monkeypatch.setattr(
        Truck, "_at_limit", staticmethod(lambda models, stroke: np.zeros(len(stroke), bool))
    )
    alone = Truck(hydro.config, trucks_per_model=1).simulate(variants, nthread=1)
    side_by_side = hydro.simulate(variants, nthread=1)
    np.testing.assert_array_equal(side_by_side.accel, alone.accel)
    # Either way the diverged run is the one marked.
    for response in (alone, side_by_side):
        np.testing.assert_array_equal(response.diverged, [True] + [False] * 7)


def test_a_diverged_run_is_marked_and_not_scored(hydro) -> None:
    """MuJoCo resets a run whose state goes bad and goes on: what it records after is not the
    truck's response, so its metrics are refused, naming the run; the others still score."""
    from hislo.sims.errors import SimulationDivergedError

    diverging = StrutCondition(np.full(4, 0.5), np.full(4, 0.05), np.zeros(4))
    fine = StrutCondition(np.full(4, 0.8), np.full(4, 0.001), np.full(4, 0.2))
    # One thread, so the diverged run is not the last its MjData steps.
    response = Truck(hydro.config, trucks_per_model=1).simulate([fine, diverging, fine], 1)
    np.testing.assert_array_equal(response.diverged, [False, True, False])
    with pytest.raises(
        SimulationDivergedError, match="run 1: the MuJoCo simulation diverged"
    ) as err:
        response.all_metrics()
    assert err.value.runs == [1]
    # It crosses processes as itself (Ray's engine re-raises a task's error in the driver).
    import pickle

    again = pickle.loads(pickle.dumps(err.value))
    assert type(again) is SimulationDivergedError and str(again) == str(err.value)
    with pytest.raises(SimulationDivergedError, match="run 1: the MuJoCo simulation diverged"):
        response.metrics(1)
    assert response.metrics(0) == hydro.simulate([fine]).metrics(0)
    # Chunked by the engine, a diverged event is named by its place among all the events.
    from hislo.sims.truck.engine import SerialEngine

    with pytest.raises(SimulationDivergedError, match="run 4: ") as err:
        SerialEngine().run(hydro, [fine] * 4 + [diverging], 2, ["aw_z"], tqdm(disable=True))
    assert err.value.runs == [4]


def test_a_truck_block_is_refused_where_its_copies_could_interact(truck) -> None:
    import copy

    import mujoco

    from hislo.sims.truck.model import TruckBlock, physics_only

    xml = physics_only(truck._build_mjcf(truck.payload_kg)).to_xml_string()
    model = copy.copy(truck._sim_model)
    assert TruckBlock.build(xml, model, 2) is not None
    model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)  # contacts on
    assert TruckBlock.build(xml, model, 2) is None
    model = copy.copy(truck._sim_model)
    model.jnt_limited[model.joint("cab_heave").id] = 1  # a limit the stroke sensors do not see
    assert TruckBlock.build(xml, model, 2) is None


def test_roll_out_refuses_what_its_unchecked_rollout_cannot_take(hydro) -> None:
    """``roll_out`` turns MuJoCo's checks off, so it checks the batch itself first."""
    condition = StrutCondition(np.full(4, 0.8), np.full(4, 0.001), np.full(4, 0.2))
    batch = hydro.prepare([condition, condition])
    mixed = type(batch)([batch.models[0], hydro.physics(condition).model.ptr], batch.initial_state)
    with pytest.raises(ValueError, match="structure"):
        hydro.roll_out(mixed)
    with pytest.raises(ValueError, match="one state per model"):
        hydro.roll_out(type(batch)(batch.models, batch.initial_state[:1]))


def test_bed_force_is_weight_ramp_plus_impact() -> None:
    load = HisloLoad(n_passes=1, dump_duration_s=1.0, drop_height_m=5.0, step_s=0.01)
    t = np.array([0.0, 0.5, 2.0])
    f = bed_force_n(load, t, 10.0)
    impact = load.pass_mass_kg / 1.0 * np.sqrt(2 * G_M_S2 * 5.0)
    assert f[0] == pytest.approx(-G_M_S2 * load.pass_mass_kg)  # all still in the dipper
    assert f[1] == pytest.approx(-G_M_S2 * load.pass_mass_kg / 2 + impact)
    assert f[2] == pytest.approx(0.0, abs=1e-6)  # landed: its weight is the model's gravity
    assert adams_step(np.array([0.0, 0.5, 1.0]), 0.0, 1.0).tolist() == [0.0, 0.5, 1.0]


def test_calibrated_new_truck_scores_like_the_source() -> None:
    scores = new_truck_scores(TruckConfig(strut_model="linear"))
    assert scores["rms_vertical_10s"] == pytest.approx(TARGETS["rms_vertical_10s"], rel=0.02)
    assert scores["rms_fore_aft_10s"] == pytest.approx(TARGETS["rms_fore_aft_10s"], rel=0.02)


def test_the_sixty_source_runs_through_the_linear_model(truck) -> None:
    """What docs/truck.md reports: this model's seat RMS falls with strut age."""
    runs = read_hislo_runs(RUNS)
    response = truck.simulate(runs.struts())
    sim = np.array([response.metrics(i, 10.0)["rms_vertical"] for i in range(len(runs.table))])
    age = runs.table["age_y"].to_numpy()
    means = {a: sim[age == a].mean() for a in (0, 3, 5, 7)}
    assert means[0] > means[3] > means[5] > means[7]
    source = runs.table["rms_vertical"].to_numpy()
    assert source[age == 7].mean() > source[age == 0].mean()  # the source's trend is the other way
    # Runs 3y-17..20: stiffer than new, damping near new: this model puts them near new.
    late = runs.table["run_id"].isin(["3y-17", "3y-18", "3y-19", "3y-20"]).to_numpy()
    assert np.all(np.abs(sim[late] / means[0] - 1) < 0.05)


def test_ageing_damps_the_sprung_modes(truck) -> None:
    aged = StrutParameters(
        np.array([9.05e6, 9.05e6, 1.314e7, 1.314e7]), np.array([1.577e6, 1.577e6, 2.056e6, 2.056e6])
    )
    new = {m["joint"]: m for m in modes(truck, NOMINAL_STRUTS)}
    old = {m["joint"]: m for m in modes(truck, aged)}
    assert old["frame_heave"]["damping_ratio"] > new["frame_heave"]["damping_ratio"]
    assert old["frame_pitch"]["damping_ratio"] > new["frame_pitch"]["damping_ratio"]


def test_hydropneumatic_polynomial_follows_the_gas_law(hydro) -> None:
    """MuJoCo's cubic spring against the polytropic law over the event's stroke range."""
    cfg = hydro.config.hydropneumatic
    cond = StrutCondition(np.full(4, 0.8), np.zeros(4), np.zeros(4))
    joint = hydropneumatic_joints(
        cfg,
        hydro.strut_context.springs,
        cond,
        NOMINAL_C_N_S_PER_M,
        hydro.strut_context.expansion_load_n,
    )[0]
    q = np.linspace(joint.static_q_m - 0.015, joint.static_q_m + 0.015, 31)
    poly = joint.force_n(q)
    exact = gas_force_n(cfg, hydro.strut_context.springs[0], 0.8, 0.0, q + cfg.design_stroke_m)
    np.testing.assert_allclose(poly, exact, rtol=0.02)


def test_hydropneumatic_ageing_is_physical(hydro) -> None:
    new = StrutCondition.new()
    gas_lost = StrutCondition(np.full(4, 0.6), np.zeros(4), np.zeros(4))
    oil_lost = StrutCondition(np.ones(4), np.full(4, 0.003), np.zeros(4))
    worn = StrutCondition(np.ones(4), np.zeros(4), np.full(4, 0.3))
    r = hydro.simulate([new, gas_lost, oil_lost, worn])
    start = r.stroke[:, 0, :]
    assert np.all(start[1] > start[0])  # nitrogen lost: the strut sags ...
    j_new, j_gas = hydro.strut_joints(new)[0], hydro.strut_joints(gas_lost)[0]
    # ... and stiffens (eq 3.19): the rate where each carries its static load.
    assert j_gas.rate_n_per_m(j_gas.static_q_m) > j_new.rate_n_per_m(j_new.static_q_m)
    assert np.all(start[2] - start[0] > 0.05)  # oil lost: sags by about dV / A
    assert hydro.strut_joints(worn)[0].damping[1] < hydro.strut_joints(new)[0].damping[1]
    rms = [r.metrics(i)["rms_vertical"] for i in range(4)]
    assert rms[1] > rms[0] and rms[3] > rms[0]


def test_warmer_gas_is_softer() -> None:
    base = TruckConfig(strut_model="hydropneumatic")
    warm = base.model_copy(
        update={
            "hydropneumatic": base.hydropneumatic.model_copy(update={"gas_temperature_k": 343.15})
        }
    )
    j_base = Truck(base).strut_joints(StrutCondition.new())[0]
    j_warm = Truck(warm).strut_joints(StrutCondition.new())[0]
    assert j_warm.rate_n_per_m(j_warm.static_q_m) < j_base.rate_n_per_m(j_base.static_q_m)


def test_a_truck_without_a_variant_has_new_struts_of_its_model(truck, hydro) -> None:
    """``physics`` and ``modes`` default to the truck's strut model's new struts."""
    assert Truck().config.strut_model == "hydropneumatic"
    for t in (truck, hydro):
        np.testing.assert_array_equal(
            t.physics().data.qpos, t.physics(t.strut_model.new_variant()).data.qpos
        )
    assert modes(hydro) == modes(hydro, StrutCondition.new())


def test_wrong_variant_type_is_rejected(truck, hydro) -> None:
    with pytest.raises(ValueError, match="linear strut model takes StrutParameters"):
        truck.strut_joints(StrutCondition.new())
    with pytest.raises(ValueError, match="hydropneumatic strut model takes a StrutCondition"):
        hydro.strut_joints(NOMINAL_STRUTS)


def test_render_a_frame(truck) -> None:
    import mujoco

    try:  # only a missing OpenGL skips; a rendering failure past that fails the test
        mujoco.GLContext(16, 16).free()
    except Exception as e:
        pytest.skip(
            f"no OpenGL context (MUJOCO_GL=egl needs Mesa's EGL, or use osmesa): "
            f"{type(e).__name__}: {e}"
        )
    frame = truck.render(at_s=0.5, height=96, width=128)
    assert frame.shape == (96, 128, 3) and frame.std() > 0


def test_diverged_runs_reads_a_stopped_clock() -> None:
    from hislo.sims.truck.model import diverged_runs

    dt = 0.002
    healthy = np.arange(6) * dt
    reset_mid = np.array([0, 1, 2, 0, 0, 0]) * dt  # reset at step 3, then the last sample held
    reset_first = np.zeros(6)  # a bad state in the first step: the clock never moves
    reset_last = np.array([0, 1, 2, 3, 4, 0]) * dt
    clock = np.stack([healthy, reset_mid, reset_first, reset_last, healthy + 5.0])
    np.testing.assert_array_equal(diverged_runs(clock), [False, True, True, True, False])
