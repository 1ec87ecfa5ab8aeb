"""The MuJoCo truck under high-impact shovel loading (needs the ``truck`` extra).

- ``truck.xml`` + :mod:`.model`: the PyMJCF model, :class:`~.model.TruckPhysics` (named getters),
  :class:`~.model.Truck` (equilibrium, ``mujoco.rollout`` batches, seat metrics).
- :mod:`.config`: :class:`~.config.TruckConfig`, validated at load.
- :mod:`.hislo_load`: the three-step force of a shovel pass on the bed.
- :mod:`.surrogate`: seat metrics over the strut state, a table built from exact runs.
- :mod:`.calibration`: fitting the truck's cab and seat to the source's new-truck values.
- :mod:`.hislo_runs`: tables of HISLO runs (strut settings and the seat RMS measured).

Nothing here is imported by ``hislo.sims`` itself, so the ageing model works without MuJoCo.
"""
