"""Argument types and output helpers shared by the ``hislo`` subcommand groups."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

Handler = Callable[[argparse.Namespace], int]


def int_at_least(minimum: int, why: str = "") -> Callable[[str], int]:
    """An argparse type: a whole number of at least ``minimum`` (``why`` says why, if given)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            reason = f" ({why})" if why else ""
            raise argparse.ArgumentTypeError(
                f"expected a whole number >= {minimum}{reason}, got {value}"
            )
        return value

    return parse


positive_int = int_at_least(1)
nonneg_int = int_at_least(0)


def seed_arg(text: str) -> int:
    """An argparse type: a random seed, a whole number in ``[0, 2**32)``
    (:data:`~hislo.sims.io.SEED_LIMIT`)."""
    from hislo.sims.io import SEED_LIMIT

    value = nonneg_int(text)
    if value >= SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"expected a seed below 2**32, got {value}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text}")
    return value


def add_paired_episode_options(p: argparse.ArgumentParser) -> None:
    """``--episodes`` and ``--seed`` of a paired comparison (episode ``i`` seeded SEED + i)."""
    p.add_argument(
        "--episodes",
        type=int_at_least(2, "a paired interval needs two"),
        default=30,
        help="paired episodes",
    )
    p.add_argument("--seed", type=seed_arg, default=1000, help="seed of the first episode")


def refuse_render_mode(env_kwargs: dict[str, Any], where: str) -> None:
    """Refuse ``render_mode`` among a command's env arguments: the command renders nothing (and
    Gymnasium would wrap the env for a human window)."""
    from hislo.sims.errors import HisloInputError

    if "render_mode" in env_kwargs:
        raise HisloInputError(
            f"{where}: render_mode {env_kwargs['render_mode']!r}: this command renders nothing; "
            "leave render_mode out (render from Python: gymnasium.make(..., "
            "render_mode='rgb_array'))"
        )


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def shown_out(args: argparse.Namespace) -> Path:
    """The ``--out`` folder as the user named it (the handler writes to its staging folder)."""
    return Path(getattr(args, "out_final", None) or args.out)


def write_html_page(args: argparse.Namespace, kind: str, report: dict[str, Any]) -> Path:
    """Write ``report.html`` into the ``--out`` folder from the report just written beside it
    (the page :mod:`hislo.agents.report` draws, as ``hislo report`` would rebuild it)."""
    from hislo.agents.report import Source, write_page

    return write_page(Source(kind, shown_out(args), report), Path(args.out) / "report.html")


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Adds "(default: X)" to an option's help where it does not say its default already and
    the default is a value (not None or False)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if action.default is None or action.default is False or "default" in text.lower():
            return text
        return super()._get_help_string(action)


def add_engine_options(p: argparse.ArgumentParser) -> None:
    """``--engine``, ``--address`` and ``--num-cpus`` for exact physics, read back by
    :func:`engine_from_args`."""
    p.add_argument(
        "--engine",
        choices=("serial", "ray"),
        default="serial",
        help="where the exact HISLO events run: serial (this process) or ray (Ray tasks, "
        "needs the scale extra); the numbers are the same, bit for bit",
    )
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="Ray cluster to join with --engine ray: auto (started with ray start) or "
        "ray://HOST:10001 (default: a local Ray)",
    )
    p.add_argument(
        "--num-cpus",
        type=positive_int,
        metavar="N",
        help="CPUs of the local Ray with --engine ray (default: all of this machine's)",
    )


def engine_from_args(args: argparse.Namespace) -> Any:
    """The exact-physics engine the options ask for; bad combinations are input errors."""
    from hislo.sims.errors import HisloInputError
    from hislo.sims.truck.engine import make_engine

    if args.address is not None and args.num_cpus is not None:
        raise HisloInputError("--num-cpus sizes a local Ray; a cluster (--address) has its own")
    if args.engine == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise HisloInputError("--engine ray needs Ray: pip install -e '.[scale]'")
    try:
        return make_engine(args.engine, args.address, args.num_cpus)
    except ValueError as e:
        raise HisloInputError(str(e)) from e


def checked_env_id(env_id: str) -> str:
    """``--env-id``'s environment, short (``hislo/...``), checked when the command runs: the ids
    live in ``hislo.envs``, which loads gymnasium, so argparse ``choices`` would load it for
    every ``hislo`` command."""
    from hislo.envs.ids import short_env_id
    from hislo.sims.errors import HisloInputError

    try:
        return short_env_id(env_id)
    except ValueError as e:
        raise HisloInputError(f"--env-id: {e}") from e


ENV_CONFIG_FILE = "env.yaml"
"""The fitted ageing model as an env config, in a fit's or a loop's output folder."""


def checked_env_yaml(config: Any, comment: str, env_kwargs: dict[str, Any] | None = None) -> str:
    """An ageing config (with ``env_kwargs``, the env's other arguments) as env-config YAML
    (:func:`~hislo.sims.ageing.fitted.env_config_yaml`),
    with a comment on how to use it and what it does not hold, after checking that it reads
    back to the same config (so a written file is one the env takes)."""
    import yaml

    from hislo.sims.ageing.config import AgeingConfig
    from hislo.sims.ageing.fitted import env_config_yaml

    lines = [
        comment,
        "",
        "Use it as it is: gymnasium.make('hislo.envs:hislo/StrutMaintenance-v0', **yaml),",
        "hislo evaluate / hislo dp --env-config, train.py --env-config. Draws are fixed at the",
        "point estimates; ageing.fitted_from holds the intervals and what was not carried.",
    ]
    effects = config.effects
    if effects:
        lines.append(
            f"Effects beyond the source's model: {', '.join(effects)} (the DP does not take "
            "them yet)."
        )
    text = env_config_yaml(config, "\n".join(lines), env_kwargs)
    # Read back as the env reads its `ageing` (EnvConfig validates it with this model; the
    # ageing commands run without gymnasium, so the env itself is not imported here).
    written = yaml.safe_load(text)
    ageing = AgeingConfig.model_validate(written.pop("ageing"))
    if ageing != config or written != (env_kwargs or {}):
        raise AssertionError("the written env config reads back as another ageing model")
    return text
