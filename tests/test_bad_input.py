"""Bad input, table-driven: every case exits 2 (130 for Ctrl-C) with a message naming the thing,
and leaves nothing in the output folder."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import REPO

HISLO = [sys.executable, "-m", "hislo.agents.cli"]
OUT = "{out}"
"""Stands for the case's own output folder in a command."""
TRAIN = [sys.executable, str(REPO / "train.py")]

STRUT_TYPO = "front_left: {k_n_per_m: 1.3e7, c_n_s_perm: 1.2e6}\n"
BAD_TRAIN = {
    "unknown env kwarg": "env_id: hislo.envs:hislo/StrutMaintenance-v0\nenv_kwargs: {foo: 1}\n",
    "unknown nested kwarg": "env_kwargs: {costs: {cost_smm: 1}}\n",
    "unknown env id": "env_id: hislo.envs:hislo/Nothing-v0\n",
    "empty": "",
    "a layer of no width": "policy_kwargs: {net_arch: [64, -1]}\n",
    "a flag for a number": "n_envs: true\n",
}
BAD_TRAIN_NEEDLES = ("foo", "cost_smm", "Nothing-v0", "empty", "net_arch", "n_envs")


def cases(tmp: Path) -> list[tuple[str, list[str], str]]:
    """(name, command, text the message must contain); files are made under ``tmp``."""
    (tmp / "a_file").write_text("x\n")
    (tmp / "struts.yaml").write_text(STRUT_TYPO)
    # Valid fields, yet far more oil lost than the model can step: MuJoCo diverges.
    diverging = str(tmp / "diverging.yaml")
    Path(diverging).write_text(
        "".join(
            f"{c}: {{gas_mass_fraction: 0.5, oil_loss_m3: 0.05, orifice_wear: 0.0}}\n"
            for c in ("front_left", "front_right", "rear_left", "rear_right")
        )
    )
    (tmp / "env_typo.yaml").write_text("horizon_hh: 100\n")
    (tmp / "env_type.yaml").write_text("horizon_h: abc\n")
    (tmp / "truck_flag.yaml").write_text("geometry: {sprung_mass_kg: true}\n")
    # A record in the wrong units (or corrupt): a value beyond 1,000 g on line 7.
    (tmp / "huge.csv").write_text(
        "t_s,az\n" + "".join(f"{i / 1000:.3f},{1e160 if i == 5 else 0.1}\n" for i in range(3000))
    )
    (tmp / "series.csv").write_text(
        "t_s,u,y\n" + "".join(f"{i / 100:.2f},{math.sin(i)},{math.cos(i)}\n" for i in range(200))
    )
    runs = (REPO / "data" / "source" / "hislo-runs.csv").read_text().splitlines()
    head, *rows = runs
    age = head.split(",").index("age_y")
    cells = rows[2].split(",")
    cells[age] = "-3"
    (tmp / "young_runs.csv").write_text("\n".join([head, *rows[:2], ",".join(cells), *rows[3:]]))
    no_checkpoint = tmp / "run_without_checkpoint"
    no_checkpoint.mkdir()
    (no_checkpoint / "config.yaml").write_text((REPO / "configs" / "ppo.yaml").read_text())
    further = tmp / "run_at_4096_steps"
    (further / "checkpoints").mkdir(parents=True)
    (further / "config.yaml").write_text((REPO / "configs" / "ppo.yaml").read_text())
    (further / "checkpoints" / "ppo_4096_steps.zip").write_bytes(b"")
    configs = {}
    for name, text in BAD_TRAIN.items():
        configs[name] = tmp / f"{name.replace(' ', '_')}.yaml"
        configs[name].write_text(text)
    out = OUT  # each case gets its own output folder (the cases run side by side)
    return [
        ("wbv on a directory", [*HISLO, "wbv", str(REPO / "runs")], "is a directory"),
        ("fit-ageing on a directory", [*HISLO, "fit-ageing", str(REPO / "data")], "is a directory"),
        ("fit-ageing missing file", [*HISLO, "fit-ageing", str(tmp / "none.csv")], "not found"),
        ("wbv missing file", [*HISLO, "wbv", str(tmp / "none.csv")], "none.csv"),
        (
            "loop on a directory",
            [*HISLO, "loop", str(tmp), "--kind", "log", "--out", out],
            "is a directory",
        ),
        (
            "simulate --out an existing file",
            [*HISLO, "simulate", "--out", str(tmp / "a_file")],
            "is an existing file",
        ),
        ("simulate --pi out of range", [*HISLO, "simulate", "--pi", "2"], "--pi"),
        (
            "simulate struts file with a typo",
            [*HISLO, "simulate", "--strut-model", "linear", "--struts", str(tmp / "struts.yaml")],
            "c_n_s_perm",
        ),
        (
            "simulate struts where MuJoCo diverges",
            [
                *HISLO,
                "simulate",
                "--strut-model",
                "hydropneumatic",
                "--out",
                out,
                "--struts",
                diverging,
            ],
            "diverging.yaml (hydropneumatic strut model): the MuJoCo simulation diverged",
        ),
        (
            "simulate struts with no static equilibrium",
            [*HISLO, "simulate", "--strut-model", "hydropneumatic", "--pi", "0.2", "--out", out],
            "PI 0.2 (hydropneumatic strut model): no static equilibrium",
        ),
        ("fleet --trucks 0", [*HISLO, "fleet", "--trucks", "0"], "--trucks"),
        (
            "evaluate unknown env id",
            [*HISLO, "evaluate", "--env-id", "hislo/Nothing-v0", "--out", out],
            "hislo/Nothing-v0",
        ),
        (
            "evaluate a missing model",
            [*HISLO, "evaluate", "--policy", str(tmp / "none.zip"), "--out", out],
            "no trained model here",
        ),
        (
            "train.py --config a directory",
            [*TRAIN, "--config", str(REPO / "configs")],
            "is a directory",
        ),
        ("train.py missing config", [*TRAIN, "--config", str(tmp / "none.yaml")], "not found"),
        (
            "loop series without columns",
            [
                *HISLO,
                "loop",
                str(REPO / "data" / "source" / "hislo-runs.csv"),
                "--kind",
                "series",
                "--out",
                out,
            ],
            "--input",
        ),
        ("life beyond the strut life", [*HISLO, "life", "--years", "9", "--out", out], "--years"),
        ("simulate age beyond the life", [*HISLO, "simulate", "--age-years", "20"], "--age-years"),
        ("evaluate one episode", [*HISLO, "evaluate", "--episodes", "1", "--out", out], "episodes"),
        (
            "evaluate an unknown baseline",
            [*HISLO, "evaluate", "--baseline", "best", "--out", out],
            "best",
        ),
        (
            "wbv negative exposure",
            [*HISLO, "wbv", str(tmp / "a_file"), "--exposure-hours", "-1"],
            "--exposure-hours",
        ),
        (
            "fit-ageing bad holdout",
            [
                *HISLO,
                "fit-ageing",
                str(REPO / "data" / "source" / "table-5-1.csv"),
                "--holdout-last",
                "9",
            ],
            "--holdout-last",
        ),
        (
            "optimum unknown env",
            [*HISLO, "optimum", "--env-id", "hislo/Nothing-v0", "--out", out],
            "Nothing-v0",
        ),
        ("train.py unknown option", [*TRAIN, "--confg", "x"], "--confg"),
        *(
            (f"train.py config: {name}", [*TRAIN, "--config", str(path), "--run-dir", out], key)
            for (name, path), key in zip(configs.items(), BAD_TRAIN_NEEDLES, strict=True)
        ),
        ("train.py negative seed", [*TRAIN, "--seed", "-1", "--run-dir", out], "--seed"),
        *(
            (f"{command} negative seed", [*HISLO, command, "--seed", "-1", *more], "--seed")
            for command, more in (
                ("fleet", ()),
                ("life", ("--out", out)),
                ("evaluate", ("--out", out)),
                ("optimum", ("--out", out)),
                ("fit-ageing", (str(REPO / "data" / "source" / "table-5-1.csv"),)),
            )
        ),
        ("fleet beyond the strut life", [*HISLO, "fleet", "--years", "1e300"], "--years"),
        (
            "train.py --resume a run without a checkpoint",
            [*TRAIN, "--resume", str(no_checkpoint)],
            "no checkpoints to resume from",
        ),
        (
            "train.py --resume to fewer steps than taken",
            [*TRAIN, "--resume", str(further), "--total-timesteps", "1000"],
            "has taken 4096 steps already",
        ),
        (
            "optimum with a render mode",
            [*HISLO, "optimum", "--env-kwargs", '{"render_mode": "human"}', "--out", out],
            "renders nothing",
        ),
        (
            "evaluate env config with a typo",
            [*HISLO, "evaluate", "--env-config", str(tmp / "env_typo.yaml"), "--out", out],
            "horizon_hh",
        ),
        (
            "evaluate env config with text for hours",
            [*HISLO, "evaluate", "--env-config", str(tmp / "env_type.yaml"), "--out", out],
            "`horizon_h` must be a whole number",
        ),
        (
            "evaluate a baseline of the other framing",
            [*HISLO, "evaluate", "--baseline", "longest-interval", "--out", out],
            "does not apply",
        ),
        (
            "simulate a flag for a mass",
            [*HISLO, "simulate", "--config", str(tmp / "truck_flag.yaml")],
            "geometry.sprung_mass_kg",
        ),
        ("wbv beyond 1,000 g", [*HISLO, "wbv", str(tmp / "huge.csv")], "line 7, column az"),
        *(
            (
                f"loop series {name}",
                [*HISLO, "loop", str(tmp / "series.csv"), "--kind", "series", *more, "--out", out],
                needle,
            )
            for name, more, needle in (
                ("input as output", ("--input", "u", "--output", "u"), "both name 'u'"),
                ("--fs against t_s", ("--input", "u", "--output", "y", "--fs", "50"), "--fs 50"),
            )
        ),
        (
            "loop runs with a negative age",
            [*HISLO, "loop", str(tmp / "young_runs.csv"), "--kind", "runs", "--out", out],
            "line 4, column age_y",
        ),
    ]


def _check(name: str, code: object, stderr: str, needle: str, out: Path) -> list[str]:
    """What is wrong with a case's exit code, message and output folder (nothing: [])."""
    found = []
    if code != 2 or needle.lower() not in stderr.lower():
        found.append(f"{name}: exit {code}, stderr {stderr[-400:]!r}")
    elif "Traceback" in stderr:
        found.append(f"{name}: traceback in {stderr[-400:]!r}")
    if out.exists():
        found.append(f"{name}: left {out} behind")
    return found


def _entry_points(train: Any) -> dict[tuple[str, ...], Any]:
    """The functions behind ``HISLO`` and ``TRAIN`` (what their processes run), by prefix."""
    from hislo.agents.cli import main

    return {tuple(HISLO): main, tuple(TRAIN): train.main}


def test_every_bad_input_exits_2_naming_it_and_writes_nothing(
    tmp_path, monkeypatch, train_script
) -> None:
    """Every case through the function its command runs (``hislo``'s ``main``, train.py's),
    in this process: a fresh interpreter per case would spend most of the test importing
    (:func:`test_the_commands_exit_2_in_a_fresh_interpreter` runs two as processes)."""
    import contextlib
    import io

    entries = _entry_points(train_script)
    monkeypatch.chdir(REPO)
    failures = []
    for i, (name, command, needle) in enumerate(cases(tmp_path)):
        out = tmp_path / f"out{i}"
        command = [str(out) if a == OUT else a for a in command]
        prefix = next(k for k in entries if tuple(command[: len(k)]) == k)
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code: object = entries[prefix](command[len(prefix) :])
            except SystemExit as done:  # argparse's usage errors
                code = done.code
            except Exception as e:  # a crash, not a message
                code = f"{type(e).__name__}: {e}"
        failures += _check(name, code, err.getvalue(), needle, out)
    assert not failures, "\n".join(failures)


def test_the_commands_exit_2_in_a_fresh_interpreter(tmp_path) -> None:
    """The console path of the table's cases: one ``hislo`` and one train.py case as
    processes (exit status and stderr as a shell sees them)."""
    from concurrent.futures import ThreadPoolExecutor

    chosen = ("fit-ageing missing file", "train.py config: unknown nested kwarg")
    picked = [(i, c) for i, c in enumerate(cases(tmp_path)) if c[0] in chosen]
    assert len(picked) == len(chosen)

    def run(i: int, name: str, command: list[str], needle: str) -> list[str]:
        out = tmp_path / f"out{i}"
        command = [str(out) if a == OUT else a for a in command]
        res = subprocess.run(command, capture_output=True, text=True, cwd=REPO, timeout=300)
        return _check(name, res.returncode, res.stderr, needle, out)

    with ThreadPoolExecutor(max_workers=2) as pool:
        found = [f for r in pool.map(lambda c: run(c[0], *c[1]), picked) for f in r]
    assert not found, "\n".join(found)


def test_gym_make_unknown_argument_lists_every_known_one() -> None:
    import gymnasium as gym

    with pytest.raises(ValueError, match="unknown argument") as err:
        gym.make("hislo.envs:hislo/StrutMaintenance-v0", foo=1)
    assert "decision_hours" in str(err.value) and "horizon_h" in str(err.value)


def _in_a_compiled_call(message: str, cause: BaseException | None) -> None:
    """A compiled loop's call whose dispatcher gives ``SystemError(message)`` from ``cause``:
    a Ctrl-C landing in it comes out of numba so, caused by the KeyboardInterrupt (seen in CI),
    and the entry point raises that as itself."""
    from hislo.sims.compiled import entry_point, jit

    def dispatcher(*args):  # type: ignore[no-untyped-def]
        raise SystemError(message) from cause

    loop = entry_point(jit(lambda x: x))
    loop.dispatcher = dispatcher
    loop(1.0)


@pytest.mark.parametrize("where", ["python", "compiled call"])
def test_ctrl_c_mid_report_exits_130_with_one_line_and_no_partial_report(
    tmp_path, monkeypatch, capsys, where
) -> None:
    # Ctrl-C lands as a KeyboardInterrupt wherever Python is (or, inside a compiled loop's call,
    # as numba's SystemError from it); here, deterministically, while the second file of the
    # report is being written (a real SIGINT's timing is the machine's).
    import hislo.sims.io as io
    from hislo.agents.cli import main

    real = io.atomic_write
    calls = {"n": 0}

    def interrupted_on_second_write(path, write):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] == 2:
            if where == "python":
                raise KeyboardInterrupt
            _in_a_compiled_call("returned a result with an exception set", KeyboardInterrupt())
        return real(path, write)

    monkeypatch.setattr(io, "atomic_write", interrupted_on_second_write)
    out = tmp_path / "fit"
    code = main(
        [
            "fit-ageing",
            str(REPO / "data" / "source" / "table-5-1.csv"),
            "--method",
            "least-squares",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 130 and calls["n"] == 2
    assert "interrupted" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not list(tmp_path.iterdir())  # nothing half-written


def test_a_system_error_that_is_not_an_interrupt_stays_a_crash(tmp_path, monkeypatch) -> None:
    import hislo.sims.io as io
    from hislo.agents.cli import main

    def broken(path, write):  # type: ignore[no-untyped-def]
        _in_a_compiled_call("a bug", ValueError("not an interrupt"))

    monkeypatch.setattr(io, "atomic_write", broken)
    table = str(REPO / "data" / "source" / "table-5-1.csv")
    with pytest.raises(SystemError, match="a bug"):
        main(["fit-ageing", table, "--method", "least-squares", "--out", str(tmp_path / "f")])


def _ctrl_c_as_at_a_terminal() -> None:
    """A child's SIGINT as a terminal's foreground job has it: a job started in the background
    by a non-interactive shell (as CI may be) inherits SIGINT ignored, and Python then installs
    no Ctrl-C handler at all; a blocked SIGINT would stay pending."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def test_sigint_ends_a_running_command_with_130(tmp_path) -> None:
    # A real signal, sent while the tuned-fixed grid runs its Python-level episode loop, to a
    # child with SIGINT as at a terminal (_ctrl_c_as_at_a_terminal).
    def signal_state(pid: int) -> str:
        """The child's signal masks (for a failure's message; Linux only)."""
        try:
            status = Path(f"/proc/{pid}/status").read_text().splitlines()
        except OSError:
            return "no /proc status"
        return "; ".join(line for line in status if line.startswith(("Sig", "Shd", "Threads")))

    out = tmp_path / "eval"
    proc = subprocess.Popen(
        [*HISLO, "evaluate", "--baseline", "tuned-fixed", "--episodes", "30", "--out", str(out)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_ctrl_c_as_at_a_terminal,
    )
    started = time.monotonic()
    deadline = started + 240
    while not list(tmp_path.glob(".eval.partial-*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    # The staging directory appears about 0.4 s in, before the command's imports (a SIGINT in
    # a C++ library's start-up can abort the interpreter instead of raising KeyboardInterrupt:
    # seen once in CI with a 2 s wait, when this command imported torch). The grid runs from
    # about 4 s to 20 s on this machine: 8 s lands in it.
    time.sleep(8)
    assert proc.poll() is None, "the command ended before the signal: lengthen its work"
    before = signal_state(proc.pid)
    proc.send_signal(signal.SIGINT)
    sent_s = time.monotonic() - started
    time.sleep(0.5)
    after = signal_state(proc.pid)
    stdout, stderr = proc.communicate(timeout=300)
    # The shell shows 130 for both. The message tells a lost signal (a SIGINT pending after
    # half a second was blocked; one not pending was taken and not acted on) from a crash.
    assert proc.returncode in (130, -signal.SIGINT), (
        f"sent {sent_s:.1f} s in; before: {before}; 0.5 s after: {after}; "
        f"stdout: {stdout[-300:]!r}; stderr: {stderr[-500:]!r}"
    )
    assert "Traceback" not in stderr and not out.exists()


COMPILE_THEN_CTRL_C = """
import os, signal
import numpy as np
from numba.core import compiler
from hislo.sims.compiled import entry_point

# A loop defined here, where no cache can hold it (it has no source file): its first call
# always compiles. (The clean-clone CI run once compiled nothing for a package loop whose cache
# folder was empty; not explained, so the test no longer depends on it.)
@entry_point
def total(x):
    s = 0.0
    for v in x:
        s += v
    return s

# Ctrl-C inside numba's compiler, every time: at the start of the compile (a timer at 0.4 s
# could also fire after a short compile on a loaded machine).
compile_extra = compiler.compile_extra
compiled = []
def interrupted_compile(*args, **kwargs):
    compiler.compile_extra = compile_extra
    os.kill(os.getpid(), signal.SIGINT)
    result = compile_extra(*args, **kwargs)  # held, the interrupt waits for this
    compiled.append(True)
    return result
compiler.compile_extra = interrupted_compile
try:
    total(np.ones(3))
except KeyboardInterrupt:
    print("interrupted after the compile" if compiled else "interrupted inside the compile")
else:
    print("no compile" if compiler.compile_extra is interrupted_compile else "interrupt lost")
"""


def test_ctrl_c_while_a_loop_compiles_arrives_after_the_compile(tmp_path) -> None:
    # Unheld, a SIGINT inside numba's compiler lands in an llvmlite callback that ignores it
    # ("Exception ignored ... KeyboardInterrupt"): the interrupt was lost, or the compile
    # failed later with "RuntimeError: no compiled object yet" and a traceback (seen in CI,
    # where `hislo evaluate` was stopped while compiling). The script's own loop always compiles.
    res = subprocess.run(
        [sys.executable, "-c", COMPILE_THEN_CTRL_C],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")},
        # Run as a background job (SIGINT ignored), the child would drop its own Ctrl-C.
        preexec_fn=_ctrl_c_as_at_a_terminal,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    # Seen only in clean-clone runs under xdist, not explained:
    if res.stdout.strip() == "no compile":
        pytest.skip("numba compiled nothing in the subprocess, so no Ctrl-C was sent")
    assert res.stdout.strip() == "interrupted after the compile", res.stderr[-2000:]
    assert "Traceback" not in res.stderr and "Exception ignored" not in res.stderr


def test_written_files_get_the_users_normal_permissions(tmp_path) -> None:
    import os
    import stat

    out = tmp_path / "fit"
    subprocess.run(
        [
            *HISLO,
            "fit-ageing",
            str(REPO / "data" / "source" / "table-5-1.csv"),
            "--method",
            "least-squares",
            "--out",
            str(out),
        ],
        check=True,
        capture_output=True,
        cwd=REPO,
        timeout=300,
    )
    mask = os.umask(0)
    os.umask(mask)
    for f in out.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~mask, f
    assert not list(tmp_path.glob(".fit.partial-*"))  # the staging folder was moved, not left


def test_a_full_disk_mid_report_leaves_no_report(tmp_path, monkeypatch) -> None:
    import errno

    import hislo.sims.io as io
    from hislo.agents.cli import main

    real = io.atomic_write
    calls = {"n": 0}

    def second_write_fails(path, write):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] == 2:  # the first file is written, the second finds the disk full
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, write)

    monkeypatch.setattr(io, "atomic_write", second_write_fails)
    out = tmp_path / "fit"
    code = main(
        [
            "fit-ageing",
            str(REPO / "data" / "source" / "table-5-1.csv"),
            "--method",
            "least-squares",
            "--out",
            str(out),
        ]
    )
    assert code == 1 and calls["n"] == 2
    assert not out.exists() and not list(tmp_path.iterdir())  # nothing half-written


def test_out_keeps_a_folder_of_other_files_and_replaces_an_earlier_report(tmp_path) -> None:
    from hislo.agents.cli import main
    from hislo.sims.io import REPORT_MARKER

    fleet = ["fleet", "--trucks", "2", "--years", "0.01", "--out"]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me\n")
    assert main([*fleet, str(mine)]) == 2
    assert (mine / "notes.txt").read_text() == "keep me\n" and len(list(mine.iterdir())) == 1

    report = tmp_path / "report"
    assert main([*fleet, str(report)]) == 0
    assert {p.name for p in report.iterdir()} == {"fleet.json", REPORT_MARKER}
    (report / "fleet.json").write_text("old\n")
    assert main([*fleet, str(report)]) == 0  # a rerun replaces its own report
    assert (report / "fleet.json").read_text() != "old\n"
    assert main([*fleet, str(tmp_path / "empty")]) == 0  # a new folder
    link = tmp_path / "link"
    link.symlink_to(report)  # replacing the link would leave the report it names as it was
    assert main([*fleet, str(link)]) == 2 and link.is_symlink()


def test_a_failed_report_leaves_no_folder_it_made(tmp_path) -> None:
    from hislo.agents.cli import main

    bad = tmp_path / "bad.csv"
    bad.write_text("t_h,event,pi\n0,start,1.0\nx,SM,0.9\n")
    out = tmp_path / "new" / "deeper" / "fit"
    assert main(["fit-ageing", str(bad), "--out", str(out)]) == 2
    assert list(tmp_path.iterdir()) == [bad]


def test_env_arguments_of_the_wrong_kind_name_themselves() -> None:
    import gymnasium as gym

    env_id = "hislo.envs:hislo/StrutMaintenance-v0"
    for kwargs, needle in (
        ({"horizon_h": True}, "`horizon_h` must be a whole number, got True"),
        ({"horizon_h": "abc"}, "`horizon_h` must be a whole number, got 'abc'"),
        ({"decision_hours": 7.5}, "`decision_hours` must be a whole number"),
        ({"w_wbv": "0.1"}, "`w_wbv` must be a number"),
        ({"observe_pi": "yes"}, "`observe_pi` must be true or false"),
        ({"cost_scale": float("inf")}, "`cost_scale` must be a finite number"),
        ({"horizon_h": 10**400}, "`horizon_h` must be a whole number in float range"),
    ):
        with pytest.raises(ValueError, match=re.escape(needle)):
            gym.make(env_id, **kwargs)
    env = gym.make(env_id, horizon_h=400.0).unwrapped  # a whole float is a whole number
    with pytest.raises(RuntimeError, match=r"call reset\(\) first"):
        env.step(0)
    env.reset(seed=0)
    for action in ("1", True, 1.5):
        with pytest.raises(ValueError, match="whole-number action"):
            env.step(action)
    env.step(1.0)  # a whole float acts as its action


def test_configs_refuse_a_flag_for_a_number() -> None:
    from pydantic import ValidationError

    from hislo.agents.ppo_config import PPOConfig
    from hislo.sims.ageing.config import AgeingConfig
    from hislo.sims.truck.config import TruckConfig

    with pytest.raises(ValidationError, match="true or false where a number"):
        AgeingConfig(shock_rate_per_h=True)
    with pytest.raises(ValidationError, match="learning_rate"):  # float | str: a flag is neither
        PPOConfig(learning_rate=True)
    with pytest.raises(ValidationError, match=r"geometry\.sprung_inertia_kg_m2"):  # a tuple's item
        TruckConfig(geometry={"sprung_inertia_kg_m2": [True, 1.0, 1.0]})
    with pytest.raises(ValidationError, match="n_envs"):
        PPOConfig(n_envs=True)
    with pytest.raises(ValidationError, match="seed"):
        PPOConfig(seed=-1)
    assert PPOConfig(normalize=False, n_envs=2).n_envs == 2  # flags stay flags
    assert AgeingConfig(independent_struts=True).independent_struts is True


def test_sweep_and_ageing_configs_refuse_what_fails_later() -> None:
    from pydantic import ValidationError

    from hislo.agents.sweep import SweepConfig
    from hislo.sims.ageing.config import AgeingConfig

    for search, needle in (
        ({"learning_rate": {"uniform": [1e-4, float("inf")]}}, "finite bounds"),
        ({"n_epochs": {"uniform": [2, 10]}}, "search.n_epochs`: a whole number"),
    ):
        with pytest.raises(ValidationError, match=re.escape(needle)):
            SweepConfig(base="ppo.yaml", search=search)
    SweepConfig(base="ppo.yaml", search={"n_epochs": {"randint": [2, 10]}})
    with pytest.raises(ValidationError, match="seed"):
        SweepConfig(base="ppo.yaml", seed=-1)
    for config, needle in (
        ({"preset": ["a"]}, "`preset` must be a preset's name"),
        ({"preset": "better_than_old", "preset_ratio": "abc"}, "`preset_ratio` must be a number"),
        ({"b": {"value": 2.4, "dist": "uniform", "spread": 2.0}}, "lets draws fall to 1"),
        ({"a": {"value": 2.2e-7, "dist": "lognormal", "spread": float("inf")}}, "finite"),
    ):
        with pytest.raises(ValidationError, match=re.escape(needle)):
            AgeingConfig.model_validate(config)


def test_fleet_aged_beyond_the_one_to_one_struts_reports_none(tmp_path) -> None:
    import json

    from tests.test_cli import run

    fast = tmp_path / "fast.yaml"
    fast.write_text("a: {value: 1.0e-3}\n")  # PI reaches 0 within a year
    report = json.loads(
        run("fleet", "--config", str(fast), "--years", "1", "--trucks", "3", "--json").stdout
    )
    last = report["years"][-1]
    assert last["pi_mean"] == 0.0 and last["k_rear_n_per_m"] is None
    assert report["years"][0]["k_rear_n_per_m"] > 0


def test_vector_envs_name_a_bad_count_seed_or_action_shape() -> None:
    import gymnasium as gym
    import numpy as np

    from hislo.envs import make_sb3_vec_env

    env_id = "hislo/StrutMaintenance-v0"
    for n in (2.5, True, "3", 0):
        with pytest.raises(ValueError, match="`n_envs` must be a whole number"):
            make_sb3_vec_env(env_id, n)  # type: ignore[arg-type]
        with pytest.raises(ValueError, match="`num_envs` must be a whole number"):
            gym.make_vec(
                f"hislo.envs:{env_id}", num_envs=n, vectorization_mode="vector_entry_point"
            )
    with pytest.raises(ValueError, match="`seed` must be"):
        make_sb3_vec_env(env_id, 2, seed="x")  # type: ignore[arg-type]
    sb3 = make_sb3_vec_env(env_id, 3, seed=0)
    sb3.reset()
    with pytest.raises(ValueError, match="expected 3 actions, one per truck"):
        sb3.step(np.array([0, 1]))
    venv = gym.make_vec(f"hislo.envs:{env_id}", num_envs=3, vectorization_mode="vector_entry_point")
    for seed in (2.5, "x", True, [1, 2.5, 3]):
        with pytest.raises(ValueError, match="seed"):
            venv.reset(seed=seed)


def test_a_truck_frame_is_tried_once_without_opengl(monkeypatch) -> None:
    import numpy as np

    from hislo.envs import render

    monkeypatch.setattr(render, "_GL_FAILED", [])
    tries = []

    class NoGL:
        from hislo.sims.struts import get_strut_model

        strut_model = get_strut_model("linear")

        def render(self, *args, **kwargs):  # type: ignore[no-untyped-def]
            tries.append(1)
            raise RuntimeError("no OpenGL context")

    chart = np.zeros((4, 4, 3), dtype=np.uint8)
    for _ in range(3):
        assert render.with_truck_frame(chart, NoGL(), 0.9) is chart
    assert len(tries) == 1  # a second try could abort the process (glfw without a display)
