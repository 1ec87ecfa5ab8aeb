"""The README's example page: ``docs/figures/report-example.html`` and its screenshot, rebuilt
from the run record committed in ``docs/reports/report-example/`` (the default config's
``train.py`` run: its config, warm start, TensorBoard events and comparison).

    python docs/report_example.py                     # the page and the screenshot, from the record
    python docs/report_example.py --record RUN_DIR    # first: RUN_DIR's comparison rerun, recorded

``--record`` reruns the run's comparison with today's code (``train.py``'s
``compare_with_baselines``: the same seeds and policies as the run's end) and copies what the
page reads into the record, the comparison's JSON without indentation. The screenshot needs
headless Chromium (``apt-get install chromium chromium-driver``); without it the page is still
written and the screenshot is skipped with a message.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
RECORD = DOCS / "reports" / "report-example"
PAGE = DOCS / "figures" / "report-example.html"
SHOT = DOCS / "figures" / "report-example.png"


def record(run_dir: Path) -> None:
    """Rerun ``run_dir``'s comparison and copy the page's inputs into :data:`RECORD`."""
    sys.path.insert(0, str(DOCS.parent))
    import train
    from hislo.agents.ppo_config import load_ppo_config

    cfg = load_ppo_config(run_dir / "config.yaml")
    steps = max(int(p.stem.split("_")[1]) for p in (run_dir / "checkpoints").glob("ppo_*.zip"))
    train.compare_with_baselines(cfg, run_dir, steps)
    if RECORD.exists():
        shutil.rmtree(RECORD)
    (RECORD / "comparison").mkdir(parents=True)
    for name in ("config.yaml", "warm_start.json"):
        shutil.copy(run_dir / name, RECORD / name)
    for events in run_dir.glob("*/events.out.tfevents.*"):
        (RECORD / events.parent.name).mkdir(exist_ok=True)
        shutil.copy(events, RECORD / events.parent.name / events.name)
    report = json.loads((run_dir / "comparison" / "report.json").read_text())
    (RECORD / "comparison" / "report.json").write_text(json.dumps(report) + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", type=Path, metavar="RUN_DIR", help="record this run first")
    args = parser.parse_args()
    if args.record is not None:
        record(args.record)
    if not (RECORD / "comparison" / "report.json").is_file():
        print(f"error: no run record in {RECORD}: make one with --record RUN_DIR", file=sys.stderr)
        return 2
    from hislo.agents.report import write_report_html
    from hislo.agents.report.browser import chromium_missing, open_chromium, read_page

    page = write_report_html(RECORD, PAGE)
    print(f"wrote {page} ({page.stat().st_size / 1e6:.1f} MB)")
    why = chromium_missing()
    if why is not None:
        print(f"screenshot skipped: {why}")
        return 0
    driver = open_chromium(width=1400, height=2400)
    try:
        read_page(driver, page)
        driver.save_screenshot(str(SHOT))  # the top of the page: training, headline, costs
    finally:
        driver.quit()
    print(f"wrote {SHOT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
