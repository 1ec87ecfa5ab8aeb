"""The trucks of a batched core as the vector envs seed and reset them (both vector APIs).

Truck ``i`` of a batch reset with seed ``s`` gets what seed ``s + i`` gives a single env
(``gymnasium.utils.seeding.np_random``); an ended truck is reset with its own generator, as a
single env's ``reset()`` goes on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from hislo.envs.core import StrutMaintenanceCore


def is_int(value: Any) -> bool:
    """An int or numpy integer, not a bool (what a seed may be)."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def truck_count(name: str, value: Any) -> int:
    """``value`` as a number of trucks, or a ``ValueError`` naming ``name``: a whole number
    >= 1 (an int, or a float such as 4.0; not a bool, a string or 2.5)."""
    whole = is_int(value) or (isinstance(value, float) and value.is_integer())
    if not whole or value < 1:
        raise ValueError(f"`{name}` must be a whole number >= 1, got {value!r}")
    return int(value)


class Trucks:
    """Seeding and resetting the trucks of a core, shared by the two vector APIs."""

    def __init__(self, core: StrutMaintenanceCore) -> None:
        self.core = core
        self.rngs: list[np.random.Generator] = []

    def generators(self, seed: int | Sequence[int | None] | None) -> list[np.random.Generator]:
        """One generator per truck: seed ``s`` gives truck ``i`` what seed ``s + i`` gives a
        single env (``gymnasium.utils.seeding.np_random``); None keeps each truck's own."""
        n = self.core.n
        if seed is None and self.rngs:
            return self.rngs
        if isinstance(seed, bool | np.bool_) or not (
            seed is None or isinstance(seed, int | np.integer | list | tuple | np.ndarray)
        ):
            raise ValueError(
                f"`seed` must be a whole number, one per truck in a list, or None; got {seed!r}"
            )
        if seed is None or isinstance(seed, int | np.integer):
            seeds: list[int | None] = (
                [None] * n if seed is None else [int(seed) + i for i in range(n)]
            )
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"one seed per truck: {n}, got {len(seeds)}")
            bad = [s for s in seeds if s is not None and not is_int(s)]
            if bad:
                raise ValueError(
                    f"`seed`: each truck's seed is a whole number or None; got {bad[0]!r}"
                )
        fresh = [seeding.np_random(s)[0] for s in seeds]
        if self.rngs:  # a None in a list keeps that truck's generator
            fresh = [
                self.rngs[i] if s is None else g
                for i, (s, g) in enumerate(zip(seeds, fresh, strict=True))
            ]
        self.rngs = fresh
        return fresh

    def reset_all(
        self, seed: int | Sequence[int | None] | None, options: dict[str, Any] | None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        options = options or {}
        unknown = set(options) - {"age_h"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: age_h")
        rngs = self.generators(seed)
        return self.core.reset(np.arange(self.core.n), rngs, options.get("age_h"))

    def reset_done(self, done: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reset the ended trucks with their own generators (as a single env's ``reset()``)."""
        index = np.flatnonzero(done)
        return self.core.reset(index, [self.rngs[i] for i in index])
