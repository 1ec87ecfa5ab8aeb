"""The environment ids and their framings, importable without torch or MuJoCo (the CLI checks
an id with these before it loads anything heavy; ``hislo.envs`` itself loads gymnasium's
registry)."""

from __future__ import annotations

from typing import Literal

Framing = Literal["shift", "interval", "fleet"]
"""How a decision step is framed: one per shift (``shift``), one per service interval, or one
per shift for every truck of a fleet sharing a workshop (``fleet``)."""

ENV_FRAMINGS: dict[str, Framing] = {
    "hislo/StrutMaintenance-v0": "shift",
    "hislo/StrutMaintenanceInterval-v0": "interval",
    "hislo/FleetMaintenance-v0": "fleet",
}
ENV_IDS: tuple[str, ...] = tuple(ENV_FRAMINGS)
TRUCK_ENV_IDS: tuple[str, ...] = tuple(i for i, f in ENV_FRAMINGS.items() if f != "fleet")
"""The single-truck envs (one truck per env; a vector env of them steps trucks together)."""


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
