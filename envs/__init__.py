"""Gymnasium environments on top of :mod:`hislo.sims` (the environment issue adds them)."""
