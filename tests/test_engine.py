"""Exact-physics engines: the Ray engine gives the serial engine's numbers, bit for bit, also
when a worker is killed mid-run; the rest of the project never imports ray."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hislo.agents.cli import main
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.engine import RayEngine, SerialEngine, make_engine, use_engine
from hislo.sims.truck.model import Truck
from hislo.sims.truck.surrogate import METRICS, exact_metrics, state_variants


def test_project_does_not_import_ray() -> None:
    code = (
        "import sys\n"
        "import hislo.agents, hislo.agents.cli, hislo.sims, hislo.envs, hislo.sims.truck.engine\n"
        "import hislo.agents.sweep, hislo.agents.cli.sweep\n"
        "print(sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.')))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_make_engine_refuses_cluster_options_without_ray() -> None:
    assert isinstance(make_engine("serial"), SerialEngine)
    with pytest.raises(ValueError, match="need --engine ray"):
        make_engine("serial", num_cpus=2)
    with pytest.raises(ValueError, match="serial, ray"):
        make_engine("dask")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["life", "--engine", "ray", "--years", "0.01"], "add --exact"),
        (["life", "--exact", "--address", "auto", "--years", "0.01"], "need --engine ray"),
        (
            ["life", "--exact", "--engine", "ray", "--address", "auto", "--num-cpus", "2"],
            "--num-cpus sizes a local Ray",
        ),
        (["evaluate", "--engine", "ray", "--episodes", "2"], "add --physics exact"),
    ],
)
def test_engine_options_bad_input(tmp_path, capsys, argv, message) -> None:
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


# -- Ray ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ray_local():
    """One local Ray of 2 CPUs for this module (engines find it and leave it running)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def events() -> tuple[Truck, list]:
    """A hydro-pneumatic truck and 24 strut variants at random states."""
    truck = Truck(TruckConfig(strut_model="hydropneumatic"))
    rng = np.random.default_rng(13)
    states = truck.strut_model.state(rng.uniform(0.4, 1.0, 24), rng.uniform(0.0, 0.1, 24))
    return truck, state_variants(truck, states)


@pytest.fixture(scope="module")
def serial_metrics(events) -> dict[str, np.ndarray]:
    truck, variants = events
    return exact_metrics(truck, variants, 512)


def test_exact_runs_show_a_bar_with_an_eta_on_a_terminal(events, monkeypatch) -> None:
    import io
    import re

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    truck, variants = events
    for stream, shown in ((Terminal(), True), (io.StringIO(), False)):  # a log file: no bar
        monkeypatch.setattr(sys, "stderr", stream)
        exact_metrics(truck, variants[:4], 2, progress=True)
        bar = stream.getvalue()
        if shown:
            assert "exact HISLO runs (serial)" in bar and "4/4" in bar
            assert re.search(r"<\d\d:\d\d", bar), bar  # elapsed<remaining: the ETA
        else:
            assert bar == ""


def test_pipelined_chunks_identical_to_one_batch(events, serial_metrics) -> None:
    """The serial engine steps a chunk while it prepares the next on the other set of model
    copies and scores the last: five uneven chunks give the one batch's metrics bit for bit."""
    truck, variants = events
    bar = _Bar()
    got = SerialEngine().run(truck, variants, 5, METRICS, bar)
    for m in METRICS:
        assert got[m].tobytes() == serial_metrics[m].tobytes(), m
    assert bar.n == bar.total == len(variants)


def test_ray_engine_identical_to_serial(ray_local, events, serial_metrics) -> None:
    truck, variants = events
    # Uneven chunks (5 events each, the last 4): the order of the merge is what is tested.
    with use_engine(RayEngine(chunk=5)):
        got = exact_metrics(truck, variants, 512)
    assert list(got) == list(METRICS)
    for m in METRICS:
        assert got[m].tobytes() == serial_metrics[m].tobytes(), m
    assert ray_local.is_initialized()  # an engine leaves a Ray it did not start running


def _names_failed_events(engine, truck, variants) -> None:  # type: ignore[no-untyped-def]
    """The engine's errors number the event as in the caller's list: a run that diverged, and
    one whose struts cannot carry the truck (no static equilibrium, found while a chunk is
    prepared)."""
    from hislo.sims.errors import (
        HisloInputError,
        NoStaticEquilibriumError,
        SimulationDivergedError,
    )
    from hislo.sims.struts.hydropneumatic import StrutCondition

    diverging = StrutCondition(np.full(4, 0.5), np.full(4, 0.05), np.zeros(4))
    sagged = StrutCondition(np.full(4, 0.2), np.zeros(4), np.zeros(4))
    with pytest.raises(SimulationDivergedError, match="run 3: ") as err:
        engine.run(truck, [*variants[:3], diverging], 2, METRICS, _Bar())
    assert err.value.runs == [3] and isinstance(err.value, HisloInputError)
    with pytest.raises(NoStaticEquilibriumError, match="run 2: no static") as no_rest:
        engine.run(truck, [*variants[:2], sagged, variants[0]], 2, METRICS, _Bar())
    assert no_rest.value.run == 2 and isinstance(no_rest.value, HisloInputError)


def test_serial_engine_names_a_failed_event_among_all_events(events) -> None:
    _names_failed_events(SerialEngine(), *events)


def test_ray_engine_names_a_failed_event_among_all_events(ray_local, events) -> None:
    """A worker's error reaches the driver as itself (it pickles), numbered as on the serial
    engine."""
    _names_failed_events(RayEngine(chunk=2), *events)


def _chunk_workers() -> list[int]:
    """Processes running a chunk now (Ray titles a worker ``ray::<task>`` while it runs one)."""
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmdline = (proc / "cmdline").read_bytes()
            except OSError:
                continue
            if cmdline.startswith(b"ray::_ray_chunk"):
                pids.append(int(proc.name))
    return pids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds workers through /proc")
def test_ray_engine_reruns_the_chunk_of_a_killed_worker(ray_local, events, serial_metrics) -> None:
    truck, variants = events
    result: dict[str, dict[str, np.ndarray]] = {}
    run = threading.Thread(
        target=lambda: result.update(
            out=RayEngine(chunk=2).run(truck, variants, 512, METRICS, _Bar())
        )
    )
    run.start()
    killed = None
    deadline = time.monotonic() + 60
    while killed is None and run.is_alive() and time.monotonic() < deadline:
        busy = _chunk_workers()
        if busy:
            killed = busy[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.005)
    run.join(timeout=120)
    assert killed is not None, "no worker was caught running a chunk"
    for m in METRICS:
        assert result["out"][m].tobytes() == serial_metrics[m].tobytes(), m


class _Bar:
    """A progress bar that counts."""

    def __init__(self) -> None:
        self.n = 0

    def reset(self, total: int) -> None:
        self.total = total

    def update(self, n: int = 1) -> None:
        self.n += n


def test_life_fleet_on_ray_identical_to_serial(ray_local, tmp_path) -> None:
    common = ["life", "--exact", "--trucks", "2", "--years", "0.002", "--seed", "3"]
    common += ["--strut-model", "linear"]
    assert main([*common, "--out", str(tmp_path / "serial")]) == 0
    assert main([*common, "--engine", "ray", "--out", str(tmp_path / "ray")]) == 0
    serial = (tmp_path / "serial" / "life.csv").read_bytes()
    assert (tmp_path / "ray" / "life.csv").read_bytes() == serial
    summary = json.loads((tmp_path / "ray" / "life.json").read_text())
    assert summary["trucks"] == 2 and summary["engine"] == "ray"
    assert [t["seed"] for t in summary["per_truck"]] == [3, 4]


def test_evaluate_exact_on_ray_identical_to_serial(ray_local, tmp_path) -> None:
    env = tmp_path / "env.yaml"
    env.write_text("horizon_h: 8\n")
    common = ["evaluate", "--baseline", "fixed-sm-40", "--episodes", "2"]
    common += ["--physics", "exact", "--env-config", str(env), "--json"]
    assert main([*common, "--out", str(tmp_path / "serial")]) == 0
    assert main([*common, "--engine", "ray", "--out", str(tmp_path / "ray")]) == 0
    serial = json.loads((tmp_path / "serial" / "report.json").read_text())
    assert serial["env_kwargs"]["physics"] == "exact"
    assert json.loads((tmp_path / "ray" / "report.json").read_text()) == serial
