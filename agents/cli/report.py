"""``hislo report``: rebuild the HTML page of an output from its saved JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from hislo.sims.errors import HisloInputError


def _cmd_report(args: argparse.Namespace) -> int:
    from hislo.agents.report import write_report_html

    out = Path(args.page) if args.page is not None else Path(args.directory) / "report.html"
    if out.is_dir():
        raise HisloInputError(f"--out {out}: a folder; give the page's file name (report.html)")
    path = write_report_html(args.directory, out)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB; opens offline from file://)")
    return 0


def add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="rebuild report.html from the JSON of an evaluation, a run, the loop, a DP or plan",
        description="One self-contained HTML page (plotly inlined: opens offline from a "
        "file:// URL) from the saved output in DIRECTORY: the --out folder of hislo evaluate, "
        "hislo loop, hislo dp or hislo plan, or a train.py run directory.",
    )
    p.add_argument("directory", metavar="DIRECTORY", help="the output folder to read")
    # dest "page": a file, not the --out folder every other command stages and replaces.
    p.add_argument(
        "--out", dest="page", default=None, help="the page's path (default: DIRECTORY/report.html)"
    )
    p.set_defaults(handler=_cmd_report)
