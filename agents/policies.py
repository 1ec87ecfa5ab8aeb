"""Every maintenance policy by name: the registry that ``hislo evaluate``, ``hislo dp``,
``train.py`` (teachers, the comparison) and the docs read.

A new baseline is one class (a :class:`~hislo.agents.policy.BatchPolicy`, in
:mod:`hislo.agents.baselines` or beside what it reads) plus one :data:`POLICIES` entry: its
name, the framings it applies to, what it is, and a factory from the env id and keyword
arguments to the policy. A name not in the registry is read as a trained model (a ``.zip`` or
a ``train.py`` run directory).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hislo.agents.policy import MaintenancePolicy
    from hislo.envs.ids import Framing

# The registry lists names without loading gymnasium (the CLI builds its help from it, and its
# ageing commands run without gymnasium): hislo.envs is imported where an env id is read.

Factory = Callable[[str, dict[str, Any]], "MaintenancePolicy"]
"""``(env_id, env_kwargs) -> policy``: the env id with its ``hislo.envs:`` prefix."""


@dataclass(frozen=True)
class PolicyEntry:
    """One registered policy.

    :param factory: ``"module:function"`` of its :data:`Factory` (imported when the policy is
        made, as Gymnasium's entry points are: listing names loads nothing), for ``framings``.
    :param framings: the framings ``factory`` serves (the fleet's is ``fleet_factory``).
    :param about: what it is, one line (the CLI's help and the docs' table).
    :param simple: cheap to build (no tuning, no DP): a baseline of every comparison.
    :param named_by_policy: reports name it by the policy's own ``name`` (a tuned schedule says
        which it chose), not by its registry name.
    """

    factory: str | None
    framings: tuple[Framing, ...]
    about: str
    simple: bool = False
    named_by_policy: bool = False
    fleet_factory: str | None = None
    """``"module:function"`` of the policy on ``hislo/FleetMaintenance-v0`` (None: none)."""

    @property
    def all_framings(self) -> tuple[Framing, ...]:
        """Every framing the policy applies to."""
        return (*self.framings, *(("fleet",) if self.fleet_factory else ()))

    def load(self, framing: Framing) -> Factory:
        """The factory function of ``framing``."""
        spec = self.fleet_factory if framing == "fleet" else self.factory
        assert spec is not None, f"no factory for {framing}"
        module, _, function = spec.partition(":")
        factory: Factory = getattr(importlib.import_module(module), function)
        return factory


BOTH: tuple[Framing, ...] = ("shift", "interval")
_BASE = "hislo.agents.baselines"
_DP = "hislo.agents.dp.policies"
_FLEET = "hislo.agents.fleet_baselines"
_FP = "hislo.agents.dp.fleet_policies"
POLICIES: dict[str, PolicyEntry] = {
    "fixed-sm-40": PolicyEntry(
        f"{_BASE}:fixed_sm_40_for",
        BOTH,
        "SM every 40 working hours, CM at each shock (the source's regime); a fleet's requests "
        "first come, first served",
        simple=True,
        fleet_factory=f"{_FLEET}:fleet_fixed_sm_40_for",
    ),
    "do-nothing": PolicyEntry(
        f"{_BASE}:do_nothing_for", ("shift",), "never maintain (until a strut fails)", simple=True
    ),
    "condition-based": PolicyEntry(
        f"{_BASE}:condition_based_for",
        ("shift",),
        "CM at each shock, SM when the measured seat RMS exceeds 3 m/s²",
        simple=True,
    ),
    "longest-interval": PolicyEntry(
        f"{_BASE}:longest_interval_for",
        ("interval",),
        "always the longest SM interval of the env's set",
        simple=True,
    ),
    "staggered-fixed": PolicyEntry(
        None,
        (),
        "the planner's habit: each truck's SM every 40 working hours, the fleet's SMs spread "
        "evenly over the shifts; CM at each shock",
        simple=True,
        fleet_factory=f"{_FLEET}:staggered_fixed_for",
    ),
    "tuned-fixed": PolicyEntry(
        f"{_BASE}:tuned_fixed_for",
        BOTH,
        "the best fixed schedule (SM interval x rebuild age) on its own seeds",
        named_by_policy=True,
    ),
    "dp-policy": PolicyEntry(
        f"{_DP}:dp_true_state_for",
        BOTH,
        "the DP policy: the action of dynamic programming on a discretised model at the env's "
        "TRUE state (about a minute to solve; a reference, not a proven optimum; alias "
        "`optimal`)",
    ),
    "certainty-equivalent": PolicyEntry(
        f"{_DP}:certainty_equivalent_for",
        BOTH,
        "the DP's action at the state estimated from the observations (so far per shift, the "
        "last reading per interval; in a fleet each truck's, first come first served)",
        fleet_factory=f"{_FP}:fleet_ce_for",
    ),
    "certainty-equivalent-urgency": PolicyEntry(
        None,
        (),
        "each truck's certainty-equivalent action, a request's priority by its urgency (the "
        "DP's value gap between servicing now and waiting)",
        fleet_factory=f"{_FP}:fleet_ce_urgency_for",
    ),
    "lagrangian-index": PolicyEntry(
        None,
        (),
        "the Lagrangian index policy: bays to the trucks whose priced service gains most, at "
        "the relaxation's prices, each truck's state estimated from its observations",
        fleet_factory=f"{_FP}:lagrangian_index_for",
    ),
    "lagrangian-index-true-state": PolicyEntry(
        None,
        (),
        "the same on each truck's TRUE state (a reference, not an observation policy)",
        fleet_factory=f"{_FP}:lagrangian_index_true_state_for",
    ),
    "certainty-equivalent-carried": PolicyEntry(
        f"{_DP}:carried_certainty_equivalent_for",
        ("shift",),
        "per shift, the certainty-equivalent estimate carried across services",
    ),
}
"""Every policy by name."""
ALIASES: dict[str, str] = {"optimal": "dp-policy"}
"""Earlier names still read (commands, configs and reports written before a rename)."""


def canonical_name(name: str) -> str:
    """The registry's name for ``name`` (itself, or what an alias stands for)."""
    return ALIASES.get(name, name)


def policy_names(env_id: str | None = None) -> list[str]:
    """The registered names (that apply to ``env_id``'s framing, if given)."""
    if env_id is None:
        return list(POLICIES)
    from hislo.envs.ids import framing_of

    framing = framing_of(env_id)
    return [name for name, e in POLICIES.items() if framing in e.all_framings]


def _full_id(env_id: str) -> str:
    return env_id if env_id.startswith("hislo.envs:") else f"hislo.envs:{env_id}"


def make_policy(
    name: str, env_id: str, env_kwargs: dict[str, Any] | None = None
) -> tuple[str, MaintenancePolicy]:
    """The registered policy ``name`` for ``env_id`` with ``env_kwargs``, and its report name.

    :raises ValueError: an unknown name, or one whose framing is not ``env_id``'s (listing
        those that apply).
    """
    from hislo.envs.ids import framing_of

    env_id = _full_id(env_id)
    name = canonical_name(name)
    entry = POLICIES.get(name)
    if entry is None:
        raise ValueError(f"unknown policy {name!r}; known: {', '.join(POLICIES)}")
    framing = framing_of(env_id)
    if framing not in entry.all_framings:
        raise ValueError(
            f"baseline {name!r} does not apply to {env_id}; use one of "
            f"{', '.join(policy_names(env_id))}"
        )
    policy = entry.load(framing)(env_id, dict(env_kwargs or {}))
    return (getattr(policy, "name", name) if entry.named_by_policy else name), policy


def baselines_for(
    env_id: str, env_kwargs: dict[str, Any] | None = None
) -> dict[str, MaintenancePolicy]:
    """The simple baselines (no tuning, no DP) of ``env_id``'s framing, by name."""
    return {
        name: make_policy(name, env_id, env_kwargs)[1]
        for name in policy_names(env_id)
        if POLICIES[name].simple
    }


def load_policy(
    spec: str, env_kwargs: dict[str, Any] | None = None, env_id: str = "hislo/StrutMaintenance-v0"
) -> tuple[str, MaintenancePolicy]:
    """A registered policy by name (in ``env_id``'s action terms), or a trained SB3 model
    (``.zip`` or a run directory); returns its report name and the policy."""
    if canonical_name(spec) in POLICIES:
        return make_policy(spec, env_id, env_kwargs)
    from hislo.agents.sb3_policy import load_sb3_policy

    return load_sb3_policy(Path(spec))


def markdown_table() -> str:
    """The registry as a markdown table (name, framings, what it is), for the docs."""
    from hislo.envs.ids import ENV_FRAMINGS

    envs = {framing: env_id for env_id, framing in ENV_FRAMINGS.items()}
    rows = ["| policy | environments | what it is |", "|---|---|---|"]
    for name, e in POLICIES.items():
        rows.append(f"| `{name}` | {', '.join(envs[f] for f in e.all_framings)} | {e.about} |")
    return "\n".join(rows) + "\n"


__all__ = [
    "ALIASES",
    "POLICIES",
    "PolicyEntry",
    "baselines_for",
    "canonical_name",
    "load_policy",
    "make_policy",
    "markdown_table",
    "policy_names",
]
