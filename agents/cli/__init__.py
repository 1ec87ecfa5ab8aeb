"""The ``hislo`` command: one entry point, subcommands grouped by what they work on.

- :mod:`.ageing`: ``fit-ageing``, ``fleet``;
- :mod:`.truck`: ``wbv``, ``simulate``, ``life``;
- :mod:`.rl`: ``evaluate``;
- :mod:`.loop`: ``loop``;
- :mod:`.dp`: ``dp`` (``optimum``, its earlier name);
- :mod:`.plan`: ``plan`` (a strut log to a plan: the loop, its model, the DP on it);
- :mod:`.report`: ``report`` (the HTML page of any of them);
- :mod:`.sweep`: ``sweep`` (Ray Tune; its folder is not staged, so ``--resume`` finds it).

Subcommands import what they need when they run, so ``hislo wbv`` or ``hislo fit-ageing`` work
without torch, gymnasium or MuJoCo installed. Bad input (a file, a value, an argument) ends with
a message on stderr naming it and exit code 2; nothing half-written is left behind.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence

from hislo.agents.cli import ageing, dp, loop, plan, report, rl, sweep, truck
from hislo.agents.cli.common import DefaultsHelpFormatter, Handler
from hislo.sims.errors import HisloInputError

# -- entry point -------------------------------------------------------------------------------
_SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    ageing.add_fit_ageing,
    ageing.add_fleet,
    truck.add_wbv,
    truck.add_simulate,
    truck.add_life,
    rl.add_evaluate,
    loop.add_loop,
    dp.add_dp,
    plan.add_plan,
    sweep.add_sweep,
    report.add_report,
)


def build_parser() -> argparse.ArgumentParser:
    """The ``hislo`` argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="hislo",
        description="hislo-gym: ageing haul-truck suspensions, whole-body vibration under "
        "high-impact shovel loading, and maintenance planning.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in _SUBCOMMANDS:
        add(sub)
    for command in sub.choices.values():  # every option's help shows its default
        command.formatter_class = DefaultsHelpFormatter
    return parser


class _HandlerFailedError(Exception):
    """A handler returned a non-zero code: its staged report is not moved into place."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def _check_out(args: argparse.Namespace) -> None:
    """Refuse, before any work is done, an ``--out`` that names an existing file or a folder
    of other files (a staged report replaces its folder whole)."""
    from hislo.sims.io import check_not_a_file, check_replaceable

    out = getattr(args, "out", None)
    if out is None:
        return
    try:
        # A staged report replaces its folder; another command (a sweep) writes into it.
        (check_replaceable if getattr(args, "staged_out", True) else check_not_a_file)(out)
    except HisloInputError as e:
        raise HisloInputError(f"--out {e}") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hislo``; returns the exit code (0 ok, 2 bad input, 130 interrupted)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        handler: Handler = args.handler
        _check_out(args)
        if getattr(args, "out", None) is None or not getattr(args, "staged_out", True):
            return handler(args)
        from hislo.sims.io import staged_folder

        # The report is built in a staging folder beside --out and moved into place whole.
        args.out_final = args.out
        with staged_folder(args.out) as staging:
            args.out = staging
            code = handler(args)
            if code != 0:
                raise _HandlerFailedError(code)
        return code
    except _HandlerFailedError as failed:
        return failed.code
    except HisloInputError as e:
        print(f"hislo {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (IsADirectoryError, NotADirectoryError, PermissionError, FileNotFoundError) as e:
        # A path the user gave that is not what the command needs (checked readers raise
        # HisloInputError; this catches the rest) is bad input, not a crash.
        print(f"hislo {args.command}: error: {e.filename}: {e.strerror}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader of our output went away (`hislo ... | head`): no message, as other
        # command-line tools; stdout to /dev/null, so the exit's final flush cannot fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as e:
        # Not the user's input but the machine (a full disk, say): one line, a failure code,
        # and the staged report removed.
        print(
            f"hislo {args.command}: error: {e.filename or ''}: {e.strerror or e}; nothing "
            "half-written was kept",
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:
        # Every report is written to a temporary file and renamed: nothing half-written stays.
        print(
            f"hislo {args.command}: interrupted; files already complete were kept, none "
            "half-written",
            file=sys.stderr,
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
