"""Per-truck random streams read ahead in blocks, so that a batch of trucks draws at once.

Each truck of a per-truck :class:`~hislo.sims.ageing.process.AgeingProcess` has its own
generators, so that truck ``i`` of a batch follows the truck alone. Drawing from them one truck
at a time costs a Python call per truck; :class:`TruckStreams` takes a block of standard draws
from each generator ahead and hands them out with one gather.

The values are the ones the generator gives one call at a time: ``standard_normal(k)`` and
``standard_exponential(k)`` give the same values as ``k`` calls in a row, and the distributions
are made from them the same way either way (:meth:`~hislo.sims.ageing.config.ParamDist.sample`
transforms its own standard normal draws; an exponential is ``scale * e``, as numpy computes it;
``tests/test_ageing.py`` checks both bit for bit). A stream that also drew another kind of value
(a uniform) would no longer line up, so every draw of a stream must go through its
:class:`TruckStreams`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

StandardKind = Literal["normal", "exponential"]
BLOCK = 64
"""Standard draws taken from a truck's generator at a time."""


def runs(trucks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The runs of equal values of sorted ``trucks``: their values, first positions, lengths."""
    # np.r_ would read better but costs about 10 µs a call, and this runs several times a step.
    first = np.ones(len(trucks), dtype=bool)
    np.not_equal(trucks[1:], trucks[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    ends = np.empty_like(starts)
    ends[:-1], ends[-1:] = starts[1:], len(trucks)
    return trucks[starts], starts, ends - starts


class TruckStreams:
    """One generator per truck, each read ahead :data:`BLOCK` standard draws of one kind.

    :param generators: one per truck.
    :param kind: ``"normal"`` (``standard_normal``) or ``"exponential"``
        (``standard_exponential``).
    """

    def __init__(self, generators: Sequence[np.random.Generator], kind: StandardKind) -> None:
        self.generators = list(generators)
        self.kind: StandardKind = kind
        self.block = np.stack([self._draw(g, BLOCK) for g in self.generators])
        self.used = np.zeros(len(self.generators), dtype=np.int64)

    def _draw(self, generator: np.random.Generator, k: int) -> np.ndarray:
        if self.kind == "normal":
            return generator.standard_normal(k)
        return generator.standard_exponential(k)

    def take(self, trucks: np.ndarray) -> np.ndarray:
        """Each entry's truck's next standard draw: a truck listed ``k`` times (``trucks`` sorted)
        gets its next ``k``, in order."""
        if len(trucks) == 0:
            return np.empty(0)
        ids, starts, counts = runs(trucks)
        return self._take(trucks, ids, starts, counts)

    def take_runs(self, ids: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """The next ``counts[r]`` draws of truck ``ids[r]`` for each ``r`` (distinct trucks,
        increasing), truck after truck: :meth:`take` of ``np.repeat(ids, counts)``."""
        ends = np.cumsum(counts)
        return self._take(np.repeat(ids, counts), ids, ends - counts, counts)

    def _take(
        self, trucks: np.ndarray, ids: np.ndarray, starts: np.ndarray, counts: np.ndarray
    ) -> np.ndarray:
        """:meth:`take`, given the runs of ``trucks`` (:func:`runs`)."""
        if counts.max() > self.block.shape[1]:
            self._widen(int(counts.max()))
        for i in ids[self.used[ids] + counts > self.block.shape[1]]:
            self._refill(int(i))
        rank = np.arange(len(trucks)) - np.repeat(starts, counts)
        values = self.block[trucks, self.used[trucks] + rank]
        self.used[ids] += counts
        return values

    def reserve(self, k: int) -> None:
        """Refill every truck's block that holds fewer than ``k`` unused draws."""
        limit = self.block.shape[1] - k
        if self.used.max() > limit:  # rarely: one reduction, not a search, on most calls
            for i in np.flatnonzero(self.used > limit):
                self._refill(int(i))

    def make_room(self, i: int) -> None:
        """More unused draws for truck ``i``: its block refilled, or every block made twice as
        wide where its block is all unused already."""
        if self.used[i] == 0:
            self._widen(2 * self.block.shape[1])
        else:
            self._refill(i)

    def _refill(self, i: int) -> None:
        """Row ``i``: truck ``i``'s unused draws, then its generator's next ones."""
        self._fill(i, self.block[i, self.used[i] :].copy())

    def _widen(self, width: int) -> None:
        """Blocks of ``width`` draws (a call asked for more than a block), unused draws kept."""
        old, used = self.block, self.used.copy()
        self.block = np.empty((len(self.generators), width))
        for i in range(len(self.generators)):
            self._fill(i, old[i, used[i] :])

    def _fill(self, i: int, left: np.ndarray) -> None:
        """Row ``i``: ``left`` (draws already taken from truck ``i``'s generator and not yet
        used), then as many new draws as fit; nothing of it used yet."""
        self.block[i, : len(left)] = left
        self.block[i, len(left) :] = self._draw(self.generators[i], self.block.shape[1] - len(left))
        self.used[i] = 0

    def adopt(self, truck: int, other: TruckStreams, other_truck: int) -> None:
        """Continue ``truck`` with ``other_truck``'s stream of ``other``: its generator and the
        draws it has read ahead (``other`` must not draw for that truck again)."""
        if other.kind != self.kind:
            raise ValueError(f"cannot continue a {self.kind} stream with a {other.kind} stream")
        left = other.block[other_truck, other.used[other_truck] :]
        if len(left) > self.block.shape[1]:
            self._widen(len(left))
        self.generators[truck] = other.generators[other_truck]
        self._fill(truck, left)
