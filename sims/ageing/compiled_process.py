"""The per-truck ageing process as compiled loops, one truck after another.

In per-truck mode every truck of an :class:`~hislo.sims.ageing.process.AgeingProcess` follows
its own streams and its hours split only at its own shock arrivals, so the trucks can be
stepped one at a time. These loops do that for :meth:`~AgeingProcess.advance` and
:meth:`~AgeingProcess.apply`, operation for operation in the order of the numpy code
(``process.py``), which stays the reference and the code of the shared-generator mode: the
same closed forms, segments, slot order and draw layout, so the same numbers. One caveat:
these loops' ``**`` and ``exp`` are the C library's ``pow`` and ``exp``, and so are numpy's on
float64 where numpy has no SIMD version for the machine (an AVX2 machine, measured); on an
AVX-512 machine numpy has its own (its ``pow`` differed in the last bit for one value in twenty
there), so the loops' numbers differ from the numpy process's in the last bits
(``tests/test_ageing.py`` compares bit for bit where numpy's ``pow`` and ``exp`` are the C
library's, to 1e-12 elsewhere).

Random draws come from the read-ahead blocks of :class:`~hislo.sims.ageing.streams.TruckStreams`
(standard exponentials for shock arrivals, standard normals for parameter draws). A loop that
finds a truck's block short puts the truck's state and stream positions back as it found them
(PI path rows already written are written again) and returns it; the caller refills that
block from the truck's generator and goes on from that truck.

State arrays are passed in :class:`~hislo.sims.ageing.process.AgeingState`'s field order.
"""

from __future__ import annotations

import numpy as np

from hislo.sims.compiled import entry_point, jit

EMPTY = -1
"""An unused shock slot (``process._EMPTY``)."""
OPERATE, SM, CM, REBUILD = 0, 1, 2, 3
""":class:`~hislo.sims.ageing.process.Maintenance` values."""
FIXED, NORMAL, LOGNORMAL = 0, 1, 2
"""How a :class:`~hislo.sims.ageing.config.ParamDist` draw is made (column 0 of ``dists``);
FIXED also stands for any distribution with zero spread."""
A, B, C, D, SM_AMOUNT, CM_AMOUNT = range(6)
"""Rows of ``dists``: :meth:`~hislo.sims.ageing.config.AgeingConfig.draws` order."""
ABSOLUTE, RELATIVE, RENEW = 0, 1, 2
"""Restoration modes (``modes[0]`` for SM, ``modes[1]`` for CM)."""
SHORT_SHOCKS, SHORT_DRAWS = 0, 1
"""Which block a stopped loop found short: its return value is ``2 * truck + which``."""
DONE = -1
State = tuple[np.ndarray, ...]
"""The state's arrays in :class:`~hislo.sims.ageing.process.AgeingState`'s field order."""
Streams = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""The read-ahead blocks and positions: shock block, shock used, draw block, draw used."""
_OPENED, _NONE_DUE = 2, 3
"""What :func:`_open_due_shocks` found, beside a short block."""


@jit
def _maximum(x: float, y: float) -> float:
    """numpy's ``maximum`` of two floats (a NaN in either comes through)."""
    return x if (x >= y or x != x) else y


@jit
def _performance_index(loss_ageing: float, loss_shock: float) -> float:
    """:func:`hislo.sims.ageing.pi.performance_index` of one strut (its copy in this file)."""
    return _maximum(1.0 - loss_ageing - loss_shock, 0.0)


@jit
def _minimum(x: float, y: float) -> float:
    """numpy's ``minimum`` of two floats."""
    return x if (x <= y or x != x) else y


@jit
def _value(dists: np.ndarray, which: int, block: np.ndarray, i: int, at: int) -> float:
    """``ParamDist.from_standard_normal`` of truck ``i``'s standard normal draw ``at`` in its
    block (not read for a fixed value)."""
    kind = int(dists[which, 0])
    if kind == FIXED:
        return dists[which, 1]
    z = block[i, at]
    if kind == NORMAL:
        return dists[which, 1] + dists[which, 2] * z
    return dists[which, 1] * np.exp(0.0 + dists[which, 2] * z)


@jit
def _random(dists: np.ndarray, which: int) -> int:
    """1 if ``dists[which]`` draws, else 0."""
    return 0 if int(dists[which, 0]) == FIXED else 1


@jit(inline=True)
def _snapshot(
    i: int,
    st: State,
    snap_f: np.ndarray,
    snap_i: np.ndarray,
    streams: Streams,
    restore: bool,
) -> None:
    """Truck ``i``'s state and stream positions into the scratch arrays, or (``restore``)
    back as they were kept."""
    shock_used, draw_used = streams[1], streams[3]
    S = st[0].shape[1]
    K = st[9].shape[2]
    f = 0
    for arr in (st[0], st[1], st[2], st[3], st[4], st[5], st[6], st[8]):
        for s in range(S):
            if restore:
                arr[i, s] = snap_f[f]
            else:
                snap_f[f] = arr[i, s]
            f += 1
    for arr3 in (st[10], st[11]):
        for s in range(S):
            for k in range(K):
                if restore:
                    arr3[i, s, k] = snap_f[f]
                else:
                    snap_f[f] = arr3[i, s, k]
                f += 1
    j = 0
    for arr2 in (st[7], st[9].reshape(st[9].shape[0], S * K)):
        for s in range(arr2.shape[1]):
            if restore:
                arr2[i, s] = snap_i[j]
            else:
                snap_i[j] = arr2[i, s]
            j += 1
    for arr1 in (st[12], st[13], st[14], st[15], st[16], st[17], st[18], shock_used, draw_used):
        if restore:
            arr1[i] = snap_i[j]
        else:
            snap_i[j] = arr1[i]
        j += 1


def scratch(n_struts: int, max_pending_shocks: int) -> tuple[np.ndarray, np.ndarray]:
    """The float and int scratch arrays that :func:`_snapshot` fills for one truck."""
    return (
        np.empty(n_struts * (8 + 2 * max_pending_shocks)),
        np.empty(n_struts * (1 + max_pending_shocks) + 9, dtype=np.int64),
    )


@jit(inline=True)
def _shock_growth(
    i: int, s: int, k: float, shock_age: np.ndarray, shock_c: np.ndarray, shock_d: np.ndarray
) -> float:
    """Damage of strut ``s``'s pending shock cycles ``k`` hours into a segment, summed over its
    slots in order from 0.0 (as ``np.add.at`` adds them)."""
    growth = 0.0
    for slot in range(shock_age.shape[2]):
        if shock_age[i, s, slot] != EMPTY:
            s0 = float(shock_age[i, s, slot])
            d = shock_d[i, s, slot]
            growth += shock_c[i, s, slot] * ((s0 + k) ** d - s0**d)
    return growth


@jit
def _age_segment(i: int, m: int, offset: int, st: State, pis: np.ndarray, write_path: bool) -> None:
    """``process._age_segment`` for truck ``i``: ``m`` hours, its path rows from ``offset``."""
    (la, cla, ls, cls, va, a, b) = (st[0], st[1], st[2], st[3], st[4], st[5], st[6])
    shock_age, shock_c, shock_d = st[9], st[10], st[11]
    S = la.shape[1]
    K = shock_age.shape[2]
    hours_since_sm = float(st[13][i])
    last = float(m)
    for s in range(S):
        t0 = va[i, s] + hours_since_sm
        bb = b[i, s]
        start = t0**bb
        if write_path:
            for j in range(m):
                k = j + 1.0
                ageing = a[i, s] * ((t0 + k) ** bb - start)
                shock = _shock_growth(i, s, k, shock_age, shock_c, shock_d)
                pis[offset + j, i, s] = _performance_index(la[i, s] + ageing, ls[i, s] + shock)
        step = a[i, s] * ((t0 + last) ** bb - start)
        d_end = _shock_growth(i, s, last, shock_age, shock_c, shock_d)
        for slot in range(K):
            if shock_age[i, s, slot] != EMPTY:
                shock_age[i, s, slot] += m
        la[i, s] += step
        cla[i, s] += step
        ls[i, s] += d_end
        cls[i, s] += d_end
    for counter in (st[12], st[13], st[14], st[15]):
        counter[i] += m


@jit
def _open_due_shocks(
    i: int,
    st: State,
    streams: Streams,
    dists: np.ndarray,
    interarrival_h: float,
    due_slot: np.ndarray,
) -> int:
    """Open a shock cycle on each strut of truck ``i`` whose next shock is due (as
    ``process._open_shocks``, then the next arrivals): ``_OPENED``, ``_NONE_DUE``, or the block
    found short (``SHORT_*``, nothing changed)."""
    n_shocks, next_shock_h, shock_age, shock_c, shock_d = st[7], st[8], st[9], st[10], st[11]
    shock_block, shock_used, draw_block, draw_used = streams
    S = next_shock_h.shape[1]
    K = shock_age.shape[2]
    age = float(st[12][i])
    n_due = 0
    n_free = 0
    for s in range(S):
        due_slot[s] = -2  # not due
        if next_shock_h[i, s] <= age:
            n_due += 1
            due_slot[s] = -1  # due, no free slot
            for slot in range(K):
                if shock_age[i, s, slot] == EMPTY:
                    due_slot[s] = slot
                    n_free += 1
                    break
    if n_due == 0:
        return _NONE_DUE
    n_random = _random(dists, C) + _random(dists, D)
    if draw_used[i] + n_random * n_free > draw_block.shape[1]:
        return SHORT_DRAWS
    if interarrival_h != np.inf and shock_used[i] + n_due > shock_block.shape[1]:
        return SHORT_SHOCKS
    base = draw_used[i]
    rank = 0
    for s in range(S):
        if due_slot[s] == -2:
            continue
        n_shocks[i, s] += 1
        slot = due_slot[s]
        if slot < 0:
            continue
        shock_age[i, s, slot] = 0
        j = 0
        c = _value(dists, C, draw_block, i, base + rank + j * n_free)
        j += _random(dists, C)
        shock_d[i, s, slot] = _value(dists, D, draw_block, i, base + rank + j * n_free)
        shock_c[i, s, slot] = c
        rank += 1
    draw_used[i] += n_random * n_free
    for s in range(S):
        if due_slot[s] == -2:
            continue
        if interarrival_h == np.inf:  # no shocks at all: none drawn
            next_shock_h[i, s] += np.inf
        else:
            next_shock_h[i, s] += interarrival_h * shock_block[i, shock_used[i]]
            shock_used[i] += 1
    return _OPENED


@jit
def _advance_truck(
    i: int,
    hours: int,
    st: State,
    pis: np.ndarray,
    write_path: bool,
    streams: Streams,
    dists: np.ndarray,
    interarrival_h: float,
    due_slot: np.ndarray,
) -> int:
    """``AgeingProcess.advance`` for truck ``i``: ``DONE`` or the block found short."""
    next_shock_h, age_h = st[8], st[12]
    S = next_shock_h.shape[1]
    done = 0
    while done < hours:
        soonest = next_shock_h[i, 0]
        for s in range(1, S):
            soonest = _minimum(soonest, next_shock_h[i, s])
        next_arrival = np.ceil(soonest) - age_h[i]
        seg = int(_minimum(float(hours - done), _maximum(1.0, next_arrival)))
        _age_segment(i, seg, done, st, pis, write_path)
        done += seg
        while True:
            status = _open_due_shocks(i, st, streams, dists, interarrival_h, due_slot)
            if status == _NONE_DUE:
                break
            if status != _OPENED:
                return status
    return DONE


@entry_point
def advance(
    hours: np.ndarray,
    st: State,
    pis: np.ndarray,
    write_path: bool,
    streams: Streams,
    dists: np.ndarray,
    interarrival_h: float,
    snap_f: np.ndarray,
    snap_i: np.ndarray,
    start: int,
) -> int:
    """Advance truck ``i`` by ``hours[i]`` hours, for ``i`` from ``start``; ``pis`` gets each
    hour's PI (with ``write_path``). Returns ``DONE``, or ``2 * truck + SHORT_*`` for the
    first truck whose block ran short (that truck's state as it was, the ones before it done).
    A truck with no hours is skipped: a shock already due on it, which only a state edited by
    hand can hold, stays unopened (the numpy code opens it while other trucks move)."""
    n = hours.shape[0]
    due_slot = np.empty(st[0].shape[1], dtype=np.int64)
    for i in range(start, n):
        if hours[i] == 0:
            continue
        _snapshot(i, st, snap_f, snap_i, streams, False)
        status = _advance_truck(
            i, hours[i], st, pis, write_path, streams, dists, interarrival_h, due_slot
        )
        if status != DONE:
            _snapshot(i, st, snap_f, snap_i, streams, True)
            return 2 * i + status
    return DONE


@jit
def _new_ageing_cycle(
    i: int,
    keep_virtual_age: bool,
    st: State,
    draw_block: np.ndarray,
    draw_used: np.ndarray,
    dists: np.ndarray,
    factor: float,
) -> None:
    """``process._new_ageing_cycle`` for truck ``i`` (its draws already checked available)."""
    cla, va, a, b = st[1], st[4], st[5], st[6]
    S = cla.shape[1]
    if keep_virtual_age:
        hours = st[13][i]
        for s in range(S):
            va[i, s] += factor * hours
    base = draw_used[i]
    j_b = _random(dists, A)
    for s in range(S):
        cla[i, s] = 0.0
        a[i, s] = _value(dists, A, draw_block, i, base + s)
        b[i, s] = _value(dists, B, draw_block, i, base + s + j_b * S)
    draw_used[i] += (_random(dists, A) + _random(dists, B)) * S


@jit
def _clear_shocks(i: int, st: State) -> None:
    """Truck ``i``'s shock cycles repaired: their slots emptied, the cycles' loss reset."""
    cycle_loss_shock, shock_age = st[3], st[9]
    for s in range(shock_age.shape[1]):
        cycle_loss_shock[i, s] = 0.0
        for k in range(shock_age.shape[2]):
            shock_age[i, s, k] = EMPTY


@jit
def _restoration(
    i: int,
    s: int,
    amount: int,
    mode: int,
    cycle_loss: np.ndarray,
    dists: np.ndarray,
    draw_block: np.ndarray,
    base: int,
) -> float:
    """``process._restoration_amount`` for strut ``s``: its draw of ``amount`` (the truck's
    draws from ``base``), times the loss of the cycle it ends where ``mode`` is relative."""
    give = _value(dists, amount, draw_block, i, base + s)
    if mode == RELATIVE:
        give = give * cycle_loss[i, s]
    return give


@entry_point
def apply(
    actions: np.ndarray,
    st: State,
    draw_block: np.ndarray,
    draw_used: np.ndarray,
    dists: np.ndarray,
    modes: np.ndarray,
    factor: float,
    floor: float,
    start: int,
) -> int:
    """Carry out ``actions[i]`` on truck ``i`` for ``i`` from ``start`` (as
    ``AgeingProcess.apply``). Returns ``DONE``, or ``2 * truck + SHORT_DRAWS`` for the first
    truck whose block of draws is short (that truck not yet changed, the ones before it done)."""
    la, cla, ls, cls, va = st[0], st[1], st[2], st[3], st[4]
    n, S = la.shape
    cycle_draws = (_random(dists, A) + _random(dists, B)) * S
    for i in range(start, n):
        act = actions[i]
        if act == OPERATE:
            continue
        if act in (SM, CM):
            amount = SM_AMOUNT if act == SM else CM_AMOUNT
            mode = modes[0] if act == SM else modes[1]
            need = cycle_draws + (0 if mode == RENEW else _random(dists, amount) * S)
        else:
            mode = RENEW
            amount = SM_AMOUNT
            need = cycle_draws
        if draw_used[i] + need > draw_block.shape[1]:
            return 2 * i + SHORT_DRAWS
        if act == SM:
            if mode == RENEW:
                for s in range(S):
                    la[i, s] = 0.0
                    va[i, s] = 0.0
            else:
                base = draw_used[i]
                for s in range(S):
                    give = _restoration(i, s, amount, mode, cla, dists, draw_block, base)
                    la[i, s] = _maximum(la[i, s] - give, floor)
                draw_used[i] += _random(dists, amount) * S
            st[16][i] += 1
            st[19][i] += 1  # SMs since the rebuild
            _new_ageing_cycle(i, mode != RENEW, st, draw_block, draw_used, dists, factor)
            st[13][i] = 0
        elif act == CM:
            if mode == RENEW:
                for s in range(S):
                    ls[i, s] = 0.0
            else:
                base = draw_used[i]
                for s in range(S):
                    give = _restoration(i, s, amount, mode, cls, dists, draw_block, base)
                    from_shock = _minimum(give, ls[i, s])
                    ls[i, s] -= from_shock
                    la[i, s] = _maximum(la[i, s] - (give - from_shock), floor)
                draw_used[i] += _random(dists, amount) * S
            _clear_shocks(i, st)
            st[17][i] += 1
            _new_ageing_cycle(i, True, st, draw_block, draw_used, dists, factor)
            st[13][i] = 0
            st[14][i] = 0
        else:  # rebuild
            for s in range(S):
                la[i, s] = 0.0
                ls[i, s] = 0.0
                va[i, s] = 0.0
            _clear_shocks(i, st)
            st[18][i] += 1
            st[19][i] = 0
            _new_ageing_cycle(i, False, st, draw_block, draw_used, dists, factor)
            st[13][i] = 0
            st[14][i] = 0
            st[15][i] = 0
    return DONE
