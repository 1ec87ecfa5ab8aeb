"""Errors raised for bad user input: config files, data files, CLI arguments.

The CLI turns :class:`HisloInputError` into a message on stderr and exit code 2, so every
message must stand on its own: what was given, where (file, line, column or config key), and
what was expected.
"""

from __future__ import annotations


class HisloInputError(ValueError):
    """A config value, data file or argument that cannot be used as given."""


class SimulationDivergedError(HisloInputError):
    """MuJoCo warned of a bad state in a run (a position, velocity or acceleration it cannot
    step: ``mujoco.rollout`` then stops the run and repeats its last sample), so the run's
    record is not the truck's response: its struts (or truck) lie where the model cannot step.

    :param runs: the runs that diverged, numbered in the caller's order.
    :param dt_s: the physics step.

    ``why`` is the message without the run numbers (for a caller that ran one event).
    """

    def __init__(self, runs: list[int], dt_s: float) -> None:
        self.runs = runs
        self.dt_s = dt_s
        self.why = (
            "the MuJoCo simulation diverged (a position, velocity or acceleration it cannot "
            "step), so there are no seat metrics to give: the struts or the truck lie outside "
            f"where the model is stable at its {dt_s * 1e3:g} ms step (hydro-pneumatic struts, "
            "say, with far more oil lost than the response table's range)"
        )
        which = f"run {runs[0]}" if len(runs) == 1 else f"runs {', '.join(map(str, runs))}"
        super().__init__(f"{which}: {self.why}")

    def __reduce__(self) -> tuple[type, tuple[list[int], float]]:
        # Rebuilt from its arguments, so it crosses processes (Ray tasks) as itself.
        return type(self), (self.runs, self.dt_s)


class NoStaticEquilibriumError(HisloInputError):
    """The truck has no static equilibrium within its struts' travel: its struts (or its
    config) cannot carry its static load, so there is no start for a HISLO event."""

    def __init__(self, worst_m_s2: float, solver: str, run: int | None = None) -> None:
        self.worst_m_s2 = worst_m_s2
        self.solver = solver
        self.run = run
        """The event's place among those asked for (None: not known)."""
        self.why = (
            f"no static equilibrium within the struts' travel (the best found leaves "
            f"{worst_m_s2:.3g} m/s^2 of acceleration; the solver: {solver}): the struts cannot "
            "carry the truck's static load (hydro-pneumatic struts with too little nitrogen "
            "left, say, or a truck config whose loads the struts were not sized for)"
        )
        super().__init__(self.why if run is None else f"run {run}: {self.why}")

    def __reduce__(self) -> tuple[type, tuple[float, str, int | None]]:
        return type(self), (self.worst_m_s2, self.solver, self.run)
