"""What a directory holds, read and checked before anything is drawn.

``hislo report DIR`` reads the outputs of five commands: ``hislo evaluate`` (``report.json``,
schema ``hislo-evaluation``), a ``train.py`` run directory (``config.yaml`` and
``comparison/report.json``, with its TensorBoard events), ``hislo loop`` (``report.json``,
schema ``hislo-loop``), ``hislo dp`` (``dp.json``, an evaluation's schema with the
DP's fields; ``optimum.json`` from before ``hislo optimum`` became ``hislo dp``) and
``hislo plan`` (``plan.json``, schema ``hislo-plan``, its evaluation inside). Each JSON
names its schema and version; an older one (written before the version
was kept) or a newer one is refused with what to run instead.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from hislo.agents.paired import SCHEMA as EVALUATION_SCHEMA
from hislo.agents.paired import SCHEMA_VERSION as EVALUATION_VERSION
from hislo.agents.plan import PLAN_SCHEMA, PLAN_SCHEMA_VERSION
from hislo.sims.errors import HisloInputError
from hislo.sims.loop.report import SCHEMA as LOOP_SCHEMA
from hislo.sims.loop.report import SCHEMA_VERSION as LOOP_VERSION

SourceKind = Literal["evaluation", "training run", "loop", "dp", "plan"]
KNOWN = (
    "report.json (hislo evaluate --out DIR, or hislo loop --out DIR), "
    "dp.json (hislo dp --out DIR), plan.json (hislo plan LOG --out DIR), "
    "or config.yaml with comparison/report.json (a train.py run directory)"
)
RERUN = {
    EVALUATION_SCHEMA: "hislo evaluate ... --out DIR (or train.py's comparison: rerun the run, "
    "or hislo evaluate --policy RUN_DIR --out DIR)",
    LOOP_SCHEMA: "hislo loop ... --out DIR",
    PLAN_SCHEMA: "hislo plan LOG --out DIR",
}


@dataclass
class Source:
    """One directory's output, its JSON checked.

    :param kind: which command wrote it.
    :param report: the evaluation (for a run: its comparison), the loop's or the DP's report.
    :param run: a training run's extras: ``config`` (its config.yaml), ``warm_start``
        (warm_start.json, if any) and ``events`` (the TensorBoard event folders).
    """

    kind: SourceKind
    directory: Path
    report: dict[str, Any]
    run: dict[str, Any] = field(default_factory=dict)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise HisloInputError(f"{path}: cannot read it ({e})") from e
    except json.JSONDecodeError as e:
        raise HisloInputError(f"{path}: not JSON ({e})") from e
    if not isinstance(data, dict):
        raise HisloInputError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def check_schema(path: Path, data: dict[str, Any], schema: str, version: int) -> None:
    """Refuse a report of another schema, or of another version of this one, by name."""
    got, got_version = data.get("schema"), data.get("schema_version")
    if got is None or got_version is None:
        raise HisloInputError(
            f"{path}: written by an older hislo-gym (no schema_version; this one reads "
            f"{schema} version {version}). Rebuild it with {RERUN.get(schema, 'its command')}."
        )
    if got != schema:
        raise HisloInputError(f"{path}: schema {got!r}, expected {schema!r}")
    if got_version != version:
        newer = isinstance(got_version, int) and got_version > version
        raise HisloInputError(
            f"{path}: {schema} version {got_version}, this hislo-gym reads version {version}"
            + (
                " (the file is newer: update hislo-gym)"
                if newer
                else f". Rebuild it with {RERUN.get(schema, 'its command')}."
            )
        )


def _evaluation(
    path: Path, data: dict[str, Any] | None = None, traces: bool = True
) -> dict[str, Any]:
    """The evaluation in ``path`` (or ``data``, read from it), checked; ``traces``: it must hold
    its first episode's traces (a plan's evaluation does not)."""
    data = _read_json(path) if data is None else data
    check_schema(path, data, EVALUATION_SCHEMA, EVALUATION_VERSION)
    for key in ("policies", "per_episode", "seed", "horizon_h", *(("traces",) if traces else ())):
        if key not in data:
            raise HisloInputError(f"{path}: no {key!r} entry (an evaluation report has one)")
    return data


def _plan(path: Path) -> dict[str, Any]:
    data = _read_json(path)
    check_schema(path, data, PLAN_SCHEMA, PLAN_SCHEMA_VERSION)
    for key in ("log", "loop", "model", "dp", "evaluation", "policy_maps"):
        if key not in data:
            raise HisloInputError(f"{path}: no {key!r} entry (a plan has one)")
    if not isinstance(data["evaluation"], dict):
        raise HisloInputError(f"{path}: its 'evaluation' is not an object")
    _evaluation(path, data["evaluation"], traces=False)
    return data


def _events(directory: Path) -> list[Path]:
    """The run's TensorBoard event folders (SB3 writes ``<name>_<n>/events.out.tfevents.*``)."""
    return sorted({p.parent for p in directory.glob("*/events.out.tfevents.*")})


def read_source(directory: str | Path) -> Source:
    """The output in ``directory``, checked; a bad or unknown one raises
    :class:`~hislo.sims.errors.HisloInputError` naming the file and what is wrong."""
    d = Path(directory)
    if not d.is_dir():
        raise HisloInputError(f"{d}: not a directory (expected the --out folder of a command)")
    if (d / "config.yaml").is_file() and (d / "comparison").is_dir():
        comparison = d / "comparison" / "report.json"
        if not comparison.is_file():
            raise HisloInputError(
                f"{d}: a train.py run directory without comparison/report.json (the run did "
                "not reach its comparison: finish it, or run hislo evaluate --policy "
                f"{d} --out DIR)"
            )
        import yaml

        run: dict[str, Any] = {
            "config": yaml.safe_load((d / "config.yaml").read_text(encoding="utf-8")) or {},
            "events": _events(d),
        }
        if (d / "warm_start.json").is_file():
            run["warm_start"] = _read_json(d / "warm_start.json")
        return Source("training run", d, _evaluation(comparison), run)
    if (d / "plan.json").is_file():
        return Source("plan", d, _plan(d / "plan.json"))
    for name in ("dp.json", "optimum.json"):
        if (d / name).is_file():
            return Source("dp", d, _evaluation(d / name))
    if (d / "report.json").is_file():
        data = _read_json(d / "report.json")
        if data.get("schema") == LOOP_SCHEMA or ("schema" not in data and "declared_model" in data):
            check_schema(d / "report.json", data, LOOP_SCHEMA, LOOP_VERSION)
            return Source("loop", d, data)
        return Source("evaluation", d, _evaluation(d / "report.json"))
    raise HisloInputError(f"{d}: holds none of the known outputs: {KNOWN}")


__all__ = ["Source", "check_schema", "read_source"]
