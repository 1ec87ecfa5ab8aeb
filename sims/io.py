"""Small I/O helpers shared by the CLI commands: atomic writes and YAML config loading."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, Literal, TypeVar, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ValidationError, ValidationInfo, field_validator

from hislo.sims.errors import HisloInputError

ModelT = TypeVar("ModelT", bound=BaseModel)

SEED_LIMIT = 2**32
"""Random seeds run from 0 to ``SEED_LIMIT - 1``: Gymnasium takes no negative seed, and
numpy's legacy seeding (which stable-baselines3 seeds) none from 2**32 on."""


def _accepts_flags(annotation: Any) -> bool:
    """Whether a field of this type takes ``True``/``False`` as themselves (``bool``, ``Any`` or
    a ``Literal`` of them among its types), not as the numbers pydantic would make of them."""
    origin = get_origin(annotation)
    if annotation in (bool, Any, object):
        return True
    if origin is Annotated:
        return _accepts_flags(get_args(annotation)[0])
    if origin in (Union, UnionType):
        return any(_accepts_flags(a) for a in get_args(annotation))
    if origin is Literal:
        return any(isinstance(v, bool) for v in get_args(annotation))
    return False


def _flag_in(value: Any, annotation: Any) -> bool:
    """Whether ``value`` holds a ``True``/``False`` where ``annotation`` takes none: itself, or
    an item of a list or tuple field (``tuple[float, float]``, ``list[int]``)."""
    if isinstance(value, bool):
        return not _accepts_flags(annotation)
    origin = get_origin(annotation)
    if origin is Annotated:
        return _flag_in(value, get_args(annotation)[0])
    if origin in (Union, UnionType):
        return all(_flag_in(value, a) for a in get_args(annotation) if a is not type(None))
    if origin in (list, tuple) and isinstance(value, list | tuple):
        items = [a for a in get_args(annotation) if a is not Ellipsis]
        if not items:
            return False
        return any(_flag_in(v, items[min(i, len(items) - 1)]) for i, v in enumerate(value))
    return False


class ConfigModel(BaseModel):
    """A validated config: pydantic's checks, and a ``true`` or ``false`` refused where a number
    goes (pydantic would read it as 1 or 0: a 1 kg truck from ``sprung_mass_kg: true``)."""

    @field_validator("*", mode="before")
    @classmethod
    def _no_flags_for_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        field = cls.model_fields.get(info.field_name or "")
        if field is not None and _flag_in(value, field.annotation):
            raise ValueError("true or false where a number (or a name) goes")
        return value


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()
"""What ``open()`` would give a new file: temporary files (0600) get it before the rename."""


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> Path:
    """Write ``path`` through ``write(tmp_path)`` and rename it into place.

    A reader never sees a half-written file and a failure leaves nothing behind.

    :param path: the final file.
    :param write: writes the whole file to the temporary path it is given.
    :return: the final path.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, final)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return final


REPORT_MARKER = ".hislo-report"
"""The file that marks a folder as a report of :func:`staged_folder`: only such a folder (or an
empty one) is ever replaced."""


def check_not_a_file(folder: str | os.PathLike[str]) -> None:
    """Refuse an existing file where a report's folder goes."""
    if Path(folder).exists() and not Path(folder).is_dir():
        raise HisloInputError(f"{folder}: is an existing file; give a folder for the report")


def check_replaceable(folder: str | os.PathLike[str]) -> None:
    """Refuse, before any work, a ``folder`` that :func:`staged_folder` must not replace: a
    symbolic link (the link, not what it names, would be replaced), an existing file, or a
    folder that holds anything and is not an earlier report (no :data:`REPORT_MARKER`), whose
    files would be lost with it."""
    path = Path(folder)
    if path.is_symlink():
        raise HisloInputError(
            f"{folder}: is a symbolic link; give the folder itself ({os.path.realpath(path)})"
        )
    check_not_a_file(path)
    if not path.is_dir() or (path / REPORT_MARKER).exists():
        return
    held = sorted(p.name for p in path.iterdir())
    if held:
        shown = ", ".join(held[:3]) + (f" and {len(held) - 3} more" if len(held) > 3 else "")
        raise HisloInputError(
            f"{folder}: is a folder that holds other files ({shown}), which the report would "
            "replace; give a new or empty folder (an earlier report there is replaced whole)"
        )


@contextlib.contextmanager
def staged_folder(final: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary folder beside ``final`` that becomes ``final`` only when the block ends
    without an error: a crash, Ctrl-C or a full disk leaves the old folder (or none), and no
    parent folder made for it.

    An existing ``final`` is replaced whole (moved aside, then removed once the new one is in):
    callers check it first with :func:`check_replaceable`. The new folder holds
    :data:`REPORT_MARKER`.
    """
    target = Path(final).absolute()
    made = [p for p in (target.parent, *target.parent.parents) if not p.exists()]
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    os.chmod(staging, 0o777 & ~_umask())
    done = False
    try:
        yield staging
        (staging / REPORT_MARKER).write_text(
            "a report of the hislo command: the command replaces this folder whole\n",
            encoding="utf-8",
        )
        old = None
        if target.exists():
            old = target.parent / f".{target.name}.old-{os.getpid()}"
            os.replace(target, old)
        os.replace(staging, target)
        done = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if not done:
            for parent in made:  # innermost first; one that holds something now stays
                with contextlib.suppress(OSError):
                    parent.rmdir()


def write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write ``obj`` as indented JSON, atomically."""

    def _write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(obj, fh, indent=2, allow_nan=False)
            fh.write("\n")

    return atomic_write(path, _write)


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` atomically."""

    def _write(tmp: str) -> None:
        Path(tmp).write_text(text, encoding="utf-8")

    return atomic_write(path, _write)


def save_figure(path: str | os.PathLike[str], fig: Any) -> Path:
    """Save a matplotlib figure as PNG, atomically, and close it."""
    import matplotlib.pyplot as plt

    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    finally:
        plt.close(fig)


def format_validation_error(source: str, err: ValidationError) -> str:
    """One line per problem, each naming the config key path, the value and the expectation."""
    lines = []
    for e in err.errors():
        key = ".".join(str(p) for p in e["loc"]) or "<top level>"
        given = e.get("input")
        shown = "" if isinstance(given, dict) else f" (got {given!r})"
        lines.append(f"{source}: `{key}`: {e['msg']}{shown}")
    return "\n".join(lines)


def input_file(path: str | os.PathLike[str], what: str = "input") -> Path:
    """``path`` as a readable file, or :class:`HisloInputError` saying what it is instead.

    :param what: what the file is, for the message (e.g. "config").
    """
    p = Path(path)
    if not p.exists():
        raise HisloInputError(f"{p}: {what} file not found")
    if p.is_dir():
        raise HisloInputError(f"{p}: is a directory; give the {what} file itself")
    if not os.access(p, os.R_OK):
        raise HisloInputError(f"{p}: {what} file is not readable (permissions)")
    return p


def read_csv_strings(path: str | os.PathLike[str], empty_hint: str = "") -> Any:
    """A CSV as a DataFrame of stripped-header string columns (blank cells stay ``""``).

    Missing, empty or unparsable files raise :class:`HisloInputError` naming the file.

    :param empty_hint: appended to the message for an empty file (what the header should be).
    """
    import pandas as pd

    p = input_file(path, "data")
    try:
        df = pd.read_csv(p, dtype=str, keep_default_na=False, skipinitialspace=True)
    except FileNotFoundError as e:
        raise HisloInputError(f"{p}: file not found") from e
    except pd.errors.EmptyDataError as e:
        raise HisloInputError(f"{p}: the file is empty{empty_hint}") from e
    except (pd.errors.ParserError, UnicodeDecodeError) as e:
        raise HisloInputError(f"{p}: not a readable CSV file: {e}") from e
    df.columns = [str(c).strip() for c in df.columns]
    return df


def read_yaml(path: str | os.PathLike[str], what: str = "config") -> Any:
    """Parse a YAML file, raising :class:`HisloInputError` naming it if absent or invalid."""
    p = input_file(path, what)
    try:
        return yaml.safe_load(p.read_text(encoding="utf-8"))
    except FileNotFoundError as e:
        raise HisloInputError(f"{p}: {what} file not found") from e
    except yaml.YAMLError as e:
        raise HisloInputError(f"{p}: not valid YAML: {e}") from e


def merged_mapping(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``extra`` on top, mappings merged key by key: env kwargs
    ``costs: {cost_sm: 3000}`` over a scenario change that one cost and keep the others."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged_mapping(out[key], value)
        else:
            out[key] = value
    return out


def read_yaml_mapping(path: str | os.PathLike[str], what: str = "config") -> dict[str, Any]:
    """A YAML file whose top level is a mapping (an empty file: ``{}``), or
    :class:`HisloInputError` naming the file."""
    raw = read_yaml(path, what)
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise HisloInputError(f"{path}: expected a mapping of keys at the top level, got {raw!r}")
    return raw


def load_yaml_model(
    path: str | os.PathLike[str], model: type[ModelT], updates: dict[str, Any] | None = None
) -> ModelT:
    """Load a YAML file into a pydantic model, raising :class:`HisloInputError` on any problem.

    :param path: the YAML file.
    :param model: the pydantic model class (``extra="forbid"`` so a mistyped key is an error).
    :param updates: top-level keys set over the file's before validation (command-line
        overrides).
    """
    p = Path(path)
    raw = read_yaml(p)
    if raw is None:
        # An empty file is more likely a mistake than a wish for every default.
        raise HisloInputError(
            f"{p}: the file is empty; give at least one key (the shipped configs/ list them)"
        )
    if not isinstance(raw, dict):
        raise HisloInputError(f"{p}: expected a mapping of keys at the top level, got {raw!r}")
    try:
        return model.model_validate(raw | (updates or {}))
    except ValidationError as e:
        raise HisloInputError(format_validation_error(str(p), e)) from e
