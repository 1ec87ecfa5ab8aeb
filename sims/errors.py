"""Errors raised for bad user input: config files, data files, CLI arguments.

The CLI turns :class:`HisloInputError` into a message on stderr and exit code 2, so every
message must stand on its own: what was given, where (file, line, column or config key), and
what was expected.
"""

from __future__ import annotations


class HisloInputError(ValueError):
    """A config value, data file or argument that cannot be used as given."""


class SimulationDivergedError(HisloInputError):
    """MuJoCo met a bad position, velocity or acceleration in a run and reset it, so the
    run's response is not the truck's: its struts (or truck) lie where the model cannot step.

    :param runs: the runs of the batch that diverged.
    """

    def __init__(self, runs: list[int], dt_s: float) -> None:
        self.runs = runs
        which = f"run {runs[0]}" if len(runs) == 1 else f"runs {', '.join(map(str, runs))}"
        super().__init__(
            f"the MuJoCo simulation of {which} diverged (a bad position, velocity or "
            f"acceleration, after which MuJoCo resets the run), so there are no seat metrics "
            f"to give: the struts or the truck lie outside where the model is stable at its "
            f"{dt_s * 1e3:g} ms step (hydro-pneumatic struts, say, with far more oil lost than "
            "the response table's range)"
        )


class NoStaticEquilibriumError(HisloInputError):
    """The truck has no static equilibrium within its struts' travel: its struts (or its
    config) cannot carry its static load, so there is no start for a HISLO event."""

    def __init__(self, worst_m_s2: float, solver: str) -> None:
        super().__init__(
            f"no static equilibrium within the struts' travel (the best found leaves "
            f"{worst_m_s2:.3g} m/s^2 of acceleration; the solver: {solver}): the struts cannot "
            "carry the truck's static load (hydro-pneumatic struts with too little nitrogen "
            "left, say, or a truck config whose loads the struts were not sized for)"
        )
