"""PPO sweeps on Ray Tune: seeds x cost scenarios x hyperparameters, each trial ``train.py``.

A sweep YAML (``configs/sweep-smoke.yaml``) names a base PPO config and what varies:

- ``overrides``: PPO config keys set for every trial (a shorter budget, say);
- ``scenarios``: named ``env_kwargs`` added to the base's (cost scenarios), one grid axis;
- ``grid``: PPO config keys and the values to try, every combination (Tune's ``grid_search``);
- ``search``: PPO config keys drawn from a distribution (``uniform``, ``loguniform``,
  ``randint``: ``[low, high]``; ``choice``: a list), ``num_samples`` draws per grid point;
- ``search_alg``: ``grid`` (the grid, with random draws of ``search``) or ``optuna`` (Optuna's
  TPE over ``search`` and the scenarios, ``num_samples`` trials; no ``grid``).

Every trial's PPO config is validated when the sweep is loaded, so an unknown key or a bad
value is an error naming it before anything runs. One trial runs ``train.py``'s ``main`` (the
same code path, one CPU, torch on one thread) in ``runs/<trial id>/`` of the sweep folder: PPO,
then the paired comparison with fixed-sm-40 and tuned-fixed (``comparison/report.json``). Its
score is the paired ratio of mean total costs, PPO over fixed-sm-40 (``cost_ratio``; lower is
better). ``ray`` is imported by :func:`run_sweep` only.
"""

from __future__ import annotations

import importlib.util
import itertools
import math
import sys
from pathlib import Path
from types import ModuleType
from typing import Any, Literal, get_args

from pydantic import ConfigDict, Field, ValidationError, model_validator

from hislo.agents.ppo_config import PPOConfig, load_ppo_config
from hislo.sims.errors import HisloInputError
from hislo.sims.io import (
    SEED_LIMIT,
    ConfigModel,
    format_validation_error,
    load_yaml_model,
    merged_mapping,
    write_text,
)

METRIC = "cost_ratio"
"""Paired ratio of mean total costs, the trial's PPO over fixed-sm-40 (lower is better)."""
TRIAL_RETRIES = 2
"""Restarts of a trial whose process or node dies (it resumes from its last checkpoint)."""
_NOT_SWEPT = ("env_kwargs", "name")  # env_kwargs vary through `scenarios`; name is the trial's


def _whole_numbers_only(key: str) -> bool:
    """Whether PPO config ``key`` takes whole numbers only (``int``, or ``int | None``)."""
    annotation = PPOConfig.model_fields[key].annotation
    kinds = set(get_args(annotation)) - {type(None)} if get_args(annotation) else {annotation}
    return kinds == {int}


class Distribution(ConfigModel):
    """One of ``uniform: [low, high]``, ``loguniform: [low, high]``, ``randint: [low, high)``,
    ``choice: [values]``."""

    model_config = ConfigDict(extra="forbid")
    uniform: tuple[float, float] | None = None
    loguniform: tuple[float, float] | None = None
    randint: tuple[int, int] | None = None
    choice: list[Any] | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> Distribution:
        given = [k for k in ("uniform", "loguniform", "randint", "choice") if getattr(self, k)]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of uniform, loguniform, randint, choice"
                + (f"; got {', '.join(given)}" if given else "")
            )
        kind = given[0]
        if kind != "choice":
            low, high = getattr(self, kind)
            if not (math.isfinite(low) and math.isfinite(high)):
                raise ValueError(f"{kind}: give finite bounds, got [{low}, {high}]")
            if not low < high:
                raise ValueError(f"{kind}: low must be below high, got [{low}, {high}]")
            if kind == "loguniform" and low <= 0:
                raise ValueError(f"loguniform: low must be positive, got {low}")
        return self

    @property
    def kind(self) -> str:
        """The distribution's name."""
        return next(k for k in ("uniform", "loguniform", "randint", "choice") if getattr(self, k))

    def extremes(self) -> list[Any]:
        """Values that bound the distribution (each checked against the PPO config)."""
        if self.choice is not None:
            return list(self.choice)
        low, high = getattr(self, self.kind)
        return [low, high - 1] if self.kind == "randint" else [low, high]

    def to_tune(self) -> Any:
        """The Ray Tune domain."""
        from ray import tune

        if self.choice is not None:
            return tune.choice(self.choice)
        low, high = getattr(self, self.kind)
        return {"uniform": tune.uniform, "loguniform": tune.loguniform, "randint": tune.randint}[
            self.kind
        ](low, high)


class SweepConfig(ConfigModel):
    """A sweep: the base PPO config and what varies; unknown keys fail by name."""

    model_config = ConfigDict(extra="forbid")
    base: Path
    """The PPO config every trial starts from; relative to the sweep file."""
    overrides: dict[str, Any] = Field(default_factory=dict)
    scenarios: dict[str, dict[str, Any]] = Field(default_factory=dict)
    """Named env_kwargs added to the base's; an empty mapping is the base's own (``base``)."""
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    search: dict[str, Distribution] = Field(default_factory=dict)
    search_alg: Literal["grid", "optuna"] = "grid"
    num_samples: int = Field(default=1, ge=1)
    """Random draws of ``search`` per grid point (grid), or trials (optuna)."""
    max_concurrent_trials: int | None = Field(default=None, ge=1)
    seed: int = Field(default=0, ge=0, lt=SEED_LIMIT)
    """Seed of Optuna's sampler."""

    @model_validator(mode="after")
    def _keys(self) -> SweepConfig:
        fields = set(PPOConfig.model_fields) - set(_NOT_SWEPT)
        for section in ("overrides", "grid", "search"):
            keys = getattr(self, section)
            unknown = sorted(
                set(keys) - fields - ({"env_kwargs"} if section == "overrides" else set())
            )
            if unknown:
                raise ValueError(
                    f"`{section}`: unknown PPO config key(s) {', '.join(unknown)}"
                    + ("; env_kwargs vary through `scenarios`" if "env_kwargs" in unknown else "")
                )
        for key, values in self.grid.items():
            if not values:
                raise ValueError(f"`grid.{key}`: give at least one value")
        for key, dist in self.search.items():
            # A draw between whole numbers is a real number: such a key takes randint or choice.
            if dist.kind in ("uniform", "loguniform") and _whole_numbers_only(key):
                raise ValueError(
                    f"`search.{key}`: a whole number; give randint: [low, high) or choice: "
                    f"[...], not {dist.kind}"
                )
        both = sorted(set(self.grid) & set(self.search))
        if both:
            raise ValueError(f"{', '.join(both)}: in both `grid` and `search`; keep one")
        if self.search_alg == "optuna":
            if self.grid:
                raise ValueError(
                    "`grid` does not go with search_alg: optuna (Optuna samples); give the "
                    "values in `search` as {choice: [...]}"
                )
            if not self.search:
                raise ValueError("search_alg: optuna needs a `search` space")
        return self

    def scenario_names(self) -> list[str]:
        """The scenarios, ``base`` alone where none is given."""
        return list(self.scenarios) or ["base"]

    def n_trials(self) -> int:
        """Trials the sweep runs."""
        if self.search_alg == "optuna":
            return self.num_samples
        points = math.prod(len(v) for v in self.grid.values()) * len(self.scenario_names())
        return points * self.num_samples


class Sweep:
    """A loaded sweep: its config, its base PPO config, and every trial's config checked.

    :param path: the sweep YAML.
    :raises HisloInputError: naming the file and key of anything wrong, or the trial values
        the PPO config refuses.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.config = load_yaml_model(self.path, SweepConfig)
        base = self.config.base
        self.base_path = base if base.is_absolute() else self.path.parent / base
        self.base = load_ppo_config(self.base_path)
        self._check_trials()

    def trial_config(self, params: dict[str, Any]) -> PPOConfig:
        """The PPO config of one trial: base, overrides, the trial's values and scenario.

        :param params: Tune's config of the trial (PPO keys and ``scenario``).
        """
        scenario = params.get("scenario", "base")
        values = {k: v for k, v in params.items() if k != "scenario"}
        data = merged_mapping(self.base.model_dump(mode="json"), self.config.overrides)
        data.update(values)
        scenario_kwargs = self.config.scenarios.get(scenario, {})
        data["env_kwargs"] = merged_mapping(data["env_kwargs"], scenario_kwargs)
        data["name"] = f"{self.base.name}-sweep"
        return PPOConfig.model_validate(data)

    def _check_trials(self) -> None:
        """Every grid point, with each search bound, is a valid PPO config; every scenario's
        env_kwargs build an environment."""
        cfg = self.config
        axes = {k: v for k, v in cfg.grid.items()}
        for key, dist in cfg.search.items():
            axes[key] = dist.extremes()
        axes["scenario"] = cfg.scenario_names()
        names = list(axes)
        checked_envs: set[str] = set()
        for combo in itertools.product(*axes.values()):
            params = dict(zip(names, combo, strict=True))
            try:
                trial = self.trial_config(params)
            except ValidationError as e:
                shown = {k: v for k, v in params.items() if k != "scenario" or cfg.scenarios}
                raise HisloInputError(
                    format_validation_error(f"{self.path} (trial {shown})", e)
                ) from e
            if params["scenario"] not in checked_envs:
                checked_envs.add(params["scenario"])
                try:
                    train_module().check_env_kwargs(trial)
                except HisloInputError as e:
                    raise HisloInputError(
                        f"{self.path}: scenario {params['scenario']!r}: {e}"
                    ) from e

    def param_space(self) -> dict[str, Any]:
        """Ray Tune's search space."""
        from ray import tune

        cfg = self.config
        space: dict[str, Any] = {k: tune.grid_search(v) for k, v in cfg.grid.items()}
        space.update({k: d.to_tune() for k, d in cfg.search.items()})
        names = cfg.scenario_names()
        if cfg.search_alg == "optuna":
            space["scenario"] = tune.choice(names)
        else:
            space["scenario"] = tune.grid_search(names)
        return space


def train_module() -> ModuleType:
    """``train.py`` of this checkout, imported as a module (its ``main`` runs a trial).

    :raises HisloInputError: no ``train.py`` beside the package folders (an install from a
        wheel has none: sweeps need a source checkout, ``pip install -e``).
    """
    if "hislo_train" in sys.modules:
        return sys.modules["hislo_train"]
    path = Path(__file__).resolve().parents[1] / "train.py"
    if not path.is_file():
        raise HisloInputError(
            f"hislo sweep runs train.py, which is not at {path}: install from a source "
            "checkout (pip install -e '.[all,scale]')"
        )
    spec = importlib.util.spec_from_file_location("hislo_train", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["hislo_train"] = module
    spec.loader.exec_module(module)
    return module


# -- one trial -------------------------------------------------------------------------------------
def trial_scores(report: dict[str, Any], run_name: str) -> dict[str, Any]:
    """The trial's scores from its ``comparison/report.json``.

    :param report: the comparison report of ``train.py``.
    :param run_name: the run directory's name (the PPO policy is ``ppo:<name>``).
    """
    ppo = f"ppo:{run_name}"
    tuned = report["tuned_fixed"]
    policies = report["policies"]
    paired = report["paired_vs_fixed_sm_40"]
    return {
        METRIC: paired[ppo]["total_cost"]["ratio_of_means"],
        "cost_ratio_vs_tuned": policies[ppo]["total_cost"]["mean"]
        / policies[tuned]["total_cost"]["mean"],
        "ppo_total_cost": policies[ppo]["total_cost"]["mean"],
        "fixed_sm_40_total_cost": policies["fixed-sm-40"]["total_cost"]["mean"],
        "tuned_fixed_total_cost": policies[tuned]["total_cost"]["mean"],
        "tuned_fixed": tuned,
        "ppo_failures": policies[ppo]["failed"]["mean"],
        "timesteps": report["timesteps"],
    }


def run_trial(params: dict[str, Any], sweep_path: str, out: str) -> None:
    """Ray Tune's trainable: ``train.py`` on the trial's config in ``runs/<trial id>/``, then
    its scores reported. A trial restarted by ``--resume`` goes on from its last checkpoint.

    :param params: the trial's values (Tune's config).
    :param sweep_path: the sweep YAML (as saved in the sweep folder).
    :param out: the sweep folder.
    """
    import json

    import yaml
    from ray import tune

    trial_id = tune.get_context().get_trial_id()
    run_dir = Path(out) / "runs" / trial_id
    report_path = run_dir / "comparison" / "report.json"
    if not report_path.is_file():
        train = train_module()
        if any((run_dir / "checkpoints").glob("ppo_*_steps.zip")):
            argv = ["--resume", str(run_dir)]
        else:
            config_path = Path(out) / "trial-configs" / f"{trial_id}.yaml"
            config_path.parent.mkdir(parents=True, exist_ok=True)
            cfg = Sweep(sweep_path).trial_config(params)
            write_text(config_path, yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
            argv = ["--config", str(config_path), "--run-dir", str(run_dir)]
        sys.argv = [str(train.__file__), *argv]  # what command.txt records
        code = train.main(argv)
        if code != 0:
            raise RuntimeError(f"train.py {' '.join(argv)} ended with exit status {code}")
    report = json.loads(report_path.read_text(encoding="utf-8"))
    tune.report({**trial_scores(report, run_dir.name), "run_dir": str(run_dir)})


# -- the sweep -------------------------------------------------------------------------------------
def run_sweep(
    sweep: Sweep,
    saved_path: Path,
    out: Path,
    address: str | None = None,
    num_cpus: int | None = None,
    resume: bool = False,
    verbose: bool = True,
) -> list[dict[str, Any]]:
    """Run (or continue) the sweep's trials on Ray Tune; one row per trial, by trial id.

    :param sweep: the loaded sweep.
    :param saved_path: the sweep YAML saved in ``out`` (what the trials read).
    :param out: the sweep folder; Tune's experiment goes to ``out/tune``.
    :param address: a Ray cluster, or None for a local Ray of ``num_cpus`` CPUs.
    :param resume: continue the experiment in ``out/tune``.
    :param verbose: Tune's progress table on the terminal.
    """
    import ray
    from ray import tune

    started = False
    if not ray.is_initialized():
        from hislo.sims.truck.engine import ray_init

        ray_init(address, num_cpus)
        started = True
    try:
        trainable = tune.with_resources(
            tune.with_parameters(run_trial, sweep_path=str(saved_path), out=str(out.resolve())),
            {"cpu": 1},
        )
        storage = out.resolve() / "tune"
        if resume:
            tuner = tune.Tuner.restore(
                str(storage), trainable, resume_unfinished=True, resume_errored=True
            )
        else:
            cfg = sweep.config
            search_alg = None
            if cfg.search_alg == "optuna":
                from ray.tune.search.optuna import OptunaSearch

                search_alg = OptunaSearch(metric=METRIC, mode="min", seed=cfg.seed)
            tuner = tune.Tuner(
                trainable,
                param_space=sweep.param_space(),
                tune_config=tune.TuneConfig(
                    metric=METRIC,
                    mode="min",
                    search_alg=search_alg,
                    num_samples=cfg.num_samples,
                    max_concurrent_trials=cfg.max_concurrent_trials,
                ),
                run_config=tune.RunConfig(
                    name="tune",
                    storage_path=str(out.resolve()),
                    verbose=1 if verbose else 0,
                    # A trial whose worker dies starts again, and goes on from its checkpoints.
                    failure_config=tune.FailureConfig(max_failures=TRIAL_RETRIES),
                ),
            )
        grid = tuner.fit()
        rows = []
        for result in (grid[i] for i in range(len(grid))):
            row: dict[str, Any] = {
                "trial_id": _trial_id(result),
                "params": dict(result.config or {}),
            }
            metrics = result.metrics or {}
            row["status"] = (
                "error" if result.error else "done" if METRIC in metrics else "unfinished"
            )
            if METRIC in metrics:
                row.update({k: metrics[k] for k in (*_SCORES, "run_dir") if k in metrics})
            if result.error:
                row["error"] = str(result.error).strip().splitlines()[-1][:300]
            rows.append(row)
        return sorted(rows, key=lambda r: r["trial_id"])
    finally:
        if started:
            ray.shutdown()


_SCORES = (
    METRIC,
    "cost_ratio_vs_tuned",
    "ppo_total_cost",
    "fixed_sm_40_total_cost",
    "tuned_fixed_total_cost",
    "tuned_fixed",
    "ppo_failures",
    "timesteps",
)


def _trial_id(result: Any) -> str:
    """The trial id of a Tune result (its metrics carry it once it has reported)."""
    metrics = result.metrics or {}
    if "trial_id" in metrics:
        return str(metrics["trial_id"])
    return Path(result.path).name


# -- the report ------------------------------------------------------------------------------------
def best_row(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The finished trial with the lowest cost ratio (None when none finished)."""
    done = [r for r in rows if r.get(METRIC) is not None]
    return min(done, key=lambda r: float(r[METRIC])) if done else None


def markdown_table(rows: list[dict[str, Any]], sweep: Sweep) -> str:
    """The trials as a markdown table, best first marked."""
    swept = [*sweep.config.grid, *sweep.config.search]
    with_scenario = bool(sweep.config.scenarios)
    best = best_row(rows)
    head = ["trial", *(["scenario"] if with_scenario else []), *swept]
    head += ["PPO / fixed-sm-40", "PPO / tuned-fixed", "PPO cost $", "tuned-fixed", "status"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        p = r["params"]
        cells = [r["trial_id"] + (" (best)" if r is best else "")]
        if with_scenario:
            cells.append(str(p.get("scenario")))
        cells += [_fmt(p.get(k)) for k in swept]
        if METRIC in r:
            cells += [
                f"{r[METRIC]:.3f}",
                f"{r['cost_ratio_vs_tuned']:.3f}",
                f"{r['ppo_total_cost']:,.0f}",
                str(r["tuned_fixed"]),
            ]
        else:
            cells += ["", "", "", ""]
        cells.append(r["status"] + (f": {r['error']}" if r.get("error") else ""))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def cost_ratio_figure(rows: list[dict[str, Any]]) -> Any:
    """Bars of each trial's cost ratio against fixed-sm-40 (1 = as costly as the schedule)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [r for r in rows if r.get(METRIC) is not None]
    fig, ax = plt.subplots(figsize=(max(5.0, 0.6 * len(done) + 2), 3.6))
    ax.bar([r["trial_id"] for r in done], [r[METRIC] for r in done], color="C0", label="PPO")
    ax.bar(
        [r["trial_id"] for r in done],
        [r["tuned_fixed_total_cost"] / r["fixed_sm_40_total_cost"] for r in done],
        fill=False,
        edgecolor="C3",
        label="tuned-fixed",
    )
    ax.axhline(1.0, color="0.3", ls="--", lw=0.8, label="fixed-sm-40")
    ax.set_ylabel("mean total cost / fixed-sm-40")
    ax.tick_params(axis="x", rotation=30, labelsize=7)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig
