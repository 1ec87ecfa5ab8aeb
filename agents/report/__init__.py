"""``report.html``: one self-contained page per output, for a planner who opens it offline.

- :mod:`.sources`: which command's output a directory holds, its JSON checked (schema, version);
- :mod:`.figures`: the plotly figures, each from that JSON;
- :mod:`.page`: the sections, the page (plotly.js inlined once) and its atomic write;
- :mod:`.palette`: colours a colour-blind reader tells apart.

``hislo evaluate``, ``hislo dp``, ``hislo loop`` and ``train.py`` write the page beside
their JSON; ``hislo report DIR`` rebuilds it from the JSON alone.
"""

from hislo.agents.report.page import build_page, render, write_page, write_report_html
from hislo.agents.report.sources import Source, read_source

__all__ = ["Source", "build_page", "read_source", "render", "write_page", "write_report_html"]
