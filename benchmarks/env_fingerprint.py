"""The hash that speed work on the environments must leave unchanged.

Steps both env ids (both strut models, start ages, the trend entries, the daily exposure and a
background, the true PI) as native vector envs of 16 trucks under random actions, and the SB3
``VecEnv`` of 8, and hashes everything they return: observations, rewards, terminations,
truncations, action masks, every info array and the final infos of finished trucks. A change
that gives the same numbers bit for bit prints the same hash; docs/benchmarks.md records it
(``4701b5d1d907de5f`` on the AVX2 machine of sessions 15-17). The hash depends on the CPU
(numpy's SIMD ``pow`` and ``exp`` differ in the last bits): compare hashes from one machine.

    python benchmarks/env_fingerprint.py
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from hislo.envs import make_sb3_vec_env
from hislo.envs.vector import StrutMaintenanceVectorEnv

CASES: list[tuple[str, dict[str, Any]]] = [
    ("shift", {}),
    ("shift", {"strut_model": "linear"}),
    (
        "shift",
        {
            "start_age_max_h": 20000,
            "horizon_h": 22000,
            "observe_trend": True,
            "exposure_metric": "vdv_excess",
            "background_aw_m_s2": 0.3,
        },
    ),
    ("interval", {}),
    (
        "interval",
        {
            "strut_model": "linear",
            "start_age_max_h": 30000,
            "horizon_h": 32000,
            "observe_pi": True,
        },
    ),
]


def fingerprint() -> str:
    """The first 16 hex digits of the SHA-256 of everything the envs return."""
    h = hashlib.sha256()

    def feed(*arrays: Any) -> None:
        for a in arrays:
            h.update(np.ascontiguousarray(a).tobytes())

    for framing, kwargs in CASES:
        env = StrutMaintenanceVectorEnv(16, framing=framing, **({"horizon_h": 3000} | kwargs))
        rng = np.random.default_rng(1)
        obs, info = env.reset(seed=5)
        feed(obs, *[info[k] for k in sorted(info)])
        for _ in range(300):
            actions = rng.integers(0, env.single_action_space.n, 16)
            if framing == "shift":
                actions = np.where(rng.uniform(size=16) < 0.7, 0, actions)
            obs, reward, terminated, truncated, info = env.step(actions)
            feed(obs, reward, terminated, truncated, env.core.action_masks())
            for key in sorted(info):
                value = info[key]
                if isinstance(value, dict):
                    continue
                if value.dtype == object:
                    feed(*(np.asarray(x) for x in value if x is not None))
                else:
                    feed(value)
            if "final_info" in info:
                feed(*[info["final_info"][k] for k in sorted(info["final_info"])])
    sb3 = make_sb3_vec_env("hislo/StrutMaintenance-v0", 8, seed=3, horizon_h=1000)
    sb3_obs = sb3.reset()
    rng = np.random.default_rng(2)
    for _ in range(200):
        sb3_obs, reward, done, infos = sb3.step(rng.integers(0, 4, 8))
        feed(sb3_obs, reward, done)
        for inf in infos:
            items = sorted(
                (k, v.tobytes() if isinstance(v, np.ndarray) else v) for k, v in inf.items()
            )
            h.update(repr(items).encode())
    return h.hexdigest()[:16]


if __name__ == "__main__":
    print(fingerprint())
