"""A mine's workshop: service bays shared by a fleet's trucks, and the queue in front of them.

The clocks: trucks work the mine's working hours (15 a day,
:data:`~hislo.sims.ageing.process.HOURS_PER_DAY`), the workshop its own hours a day (16 by
default: two mechanics' shifts; 24 around the clock), so one shift of ``W`` working hours is
``W * hours / 15`` bay-hours of each bay (8.53 for an 8-hour shift at 16 hours; the 35 idle days
of a mine's year are not modelled). A job (SM, CM or rebuild) holds one bay for its downtime
hours, bay hours, and carries over from shift to shift until it is done.

A truck sent to the workshop stops hauling at once: it waits in the queue until a bay is free,
then is in the bay until its job ends, and hauls the rest of that shift's working hours (the
working hours of the shift's bay time left after its return, rounded down). The queue is served
by priority (a higher level first), first come first served among equals (trucks sent at the
same shift in truck order). A truck neither ages nor meets shocks while it does not haul.

:func:`run_shift` steps every fleet's workshop through one shift in a compiled loop.
"""

from __future__ import annotations

import numpy as np

from hislo.sims.ageing.process import HOURS_PER_DAY
from hislo.sims.compiled import entry_point

CLOCK_HOURS_PER_DAY = 24
WORKING, QUEUED, IN_BAY = 0, 1, 2
"""A truck's status."""


def bay_hours_per_shift(
    working_hours: int | np.ndarray, workshop_hours_per_day: float = CLOCK_HOURS_PER_DAY
) -> np.ndarray:
    """Bay-hours of one bay in a shift of ``working_hours`` working hours, for a workshop that
    works ``workshop_hours_per_day`` hours a day (trucks work 15)."""
    return np.asarray(working_hours) * (workshop_hours_per_day / HOURS_PER_DAY)


@entry_point
def run_shift(
    status: np.ndarray,
    job_left_h: np.ndarray,
    queue_key: np.ndarray,
    bay_truck: np.ndarray,
    n_trucks: int,
    shift_bay_h: np.ndarray,
    working_hours: np.ndarray,
    worked_h: np.ndarray,
    started: np.ndarray,
    wait_bay_h: np.ndarray,
    busy_bay_h: np.ndarray,
) -> None:
    """One shift of every fleet's workshop, in place.

    Trucks ``f * n_trucks + i`` form fleet ``f``. Before the call, the trucks sent this shift
    are ``QUEUED`` with their job's bay hours in ``job_left_h`` and their place in
    ``queue_key`` (lower first: the fleet's order of service).

    :param status: per truck, ``WORKING``, ``QUEUED`` or ``IN_BAY``.
    :param job_left_h: per truck, bay hours its job still needs (in a bay or queued).
    :param queue_key: per truck, its order in the queue (lower is served first).
    :param bay_truck: ``(fleets, bays)``, the truck in each bay (its index in the fleet; -1: free).
    :param shift_bay_h: per fleet, bay-hours in its shift (:func:`bay_hours_per_shift`).
    :param working_hours: per fleet, working hours in its shift.
    :param worked_h: out, working hours each truck hauls in the shift.
    :param started: out, whether a truck's job started in the shift (its maintenance is done).
    :param wait_bay_h: out, bay-hours (clock) each truck spent queued in the shift.
    :param busy_bay_h: out, ``(fleets,)`` bay-hours the bays were busy in the shift.
    """
    n_fleets, n_bays = bay_truck.shape
    for f in range(n_fleets):
        base = f * n_trucks
        shift_h = shift_bay_h[f]
        working = working_hours[f]
        # Working trucks haul the whole shift; the others until they come back.
        returned_at = np.full(n_trucks, -1.0)  # clock time of return (-1: not back)
        for i in range(n_trucks):
            t = base + i
            started[t] = False
            wait_bay_h[t] = 0.0
            worked_h[t] = working if status[t] == WORKING else 0
        now = 0.0
        busy = 0.0
        while True:
            # Fill the free bays from the queue, highest priority first.
            for b in range(n_bays):
                if bay_truck[f, b] >= 0:
                    continue
                best = -1
                for i in range(n_trucks):
                    t = base + i
                    if status[t] == QUEUED and (best < 0 or queue_key[t] < queue_key[base + best]):
                        best = i
                if best < 0:
                    break
                t = base + best
                status[t] = IN_BAY
                started[t] = True
                wait_bay_h[t] += now
                bay_truck[f, b] = best
            # The next job to end, or the shift's end.
            step = shift_h - now
            for b in range(n_bays):
                if bay_truck[f, b] >= 0:
                    step = min(step, job_left_h[base + bay_truck[f, b]])
            for b in range(n_bays):
                if bay_truck[f, b] >= 0:
                    t = base + bay_truck[f, b]
                    job_left_h[t] -= step
                    busy += step
            now += step
            for b in range(n_bays):
                i = bay_truck[f, b]
                if i >= 0 and job_left_h[base + i] <= 1e-9:
                    job_left_h[base + i] = 0.0
                    status[base + i] = WORKING
                    returned_at[i] = now
                    bay_truck[f, b] = -1
            if now >= shift_h - 1e-9:
                break
        busy_bay_h[f] = busy
        for i in range(n_trucks):
            t = base + i
            if status[t] == QUEUED:  # no bay all shift
                wait_bay_h[t] += shift_h
            if returned_at[i] >= 0.0:
                left = (shift_h - returned_at[i]) / shift_h * working
                worked_h[t] = int(np.floor(left + 1e-9))
