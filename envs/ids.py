"""The environment ids and their framings, importable without torch or MuJoCo (the CLI checks
an id with these before it loads anything heavy; ``hislo.envs`` itself loads gymnasium's
registry)."""

from __future__ import annotations

from typing import Literal

Framing = Literal["shift", "interval"]
"""How a decision step is framed: one per shift (``shift``) or one per service interval."""

ENV_FRAMINGS: dict[str, Framing] = {
    "hislo/StrutMaintenance-v0": "shift",
    "hislo/StrutMaintenanceInterval-v0": "interval",
}
ENV_IDS: tuple[str, ...] = tuple(ENV_FRAMINGS)


def short_env_id(env_id: str) -> str:
    """A known environment id without the ``hislo.envs:`` prefix (given with it or not).

    :raises ValueError: for an unknown id, listing the known ones.
    """
    short = env_id.removeprefix("hislo.envs:")
    if short not in ENV_FRAMINGS:
        raise ValueError(f"unknown environment id {env_id!r}; known: {', '.join(ENV_FRAMINGS)}")
    return short


def framing_of(env_id: str) -> Framing:
    """The framing of an environment id (with or without the ``hislo.envs:`` prefix)."""
    return ENV_FRAMINGS[short_env_id(env_id)]
