"""Colours and line styles a colour-blind reader can tell apart.

Okabe and Ito's eight colours (Color Universal Design, 2008: distinct under the common colour
vision deficiencies); past eight, the colours repeat with another dash so no two policies look
alike. The reference schedule (fixed-sm-40) is always black.
"""

from __future__ import annotations

from hislo.agents.paired import REFERENCE

OKABE_ITO = (
    "#0072B2",  # blue
    "#E69F00",  # orange
    "#009E73",  # bluish green
    "#D55E00",  # vermillion
    "#CC79A7",  # reddish purple
    "#56B4E9",  # sky blue
    "#F0E442",  # yellow (last: low contrast on white)
)
BLACK = "#000000"
DASHES = ("solid", "dash", "dot", "dashdot")
ACTION_SYMBOLS = {1: "circle-open", 2: "diamond", 3: "star"}  # Maintenance.SM, CM, REBUILD
"""Marker of each maintenance action (SM, CM, rebuild) on a timeline."""


class Palette:
    """A colour and a dash per policy, the same in every figure of a page.

    :param names: the policies, in the report's order.
    """

    def __init__(self, names: list[str]) -> None:
        self.names = list(names)
        self._style: dict[str, tuple[str, str]] = {}
        others = [n for n in self.names if n != REFERENCE]
        for i, name in enumerate(others):
            self._style[name] = (
                OKABE_ITO[i % len(OKABE_ITO)],
                DASHES[(i // len(OKABE_ITO)) % len(DASHES)],
            )
        if REFERENCE in self.names:
            self._style[REFERENCE] = (BLACK, "solid")

    def colour(self, name: str) -> str:
        """The policy's colour (hex)."""
        return self._style[name][0]

    def dash(self, name: str) -> str:
        """The policy's line dash (plotly's names)."""
        return self._style[name][1]


def part_colours(parts: list[str]) -> dict[str, str]:
    """A colour per cost part (black included: parts are at most eight)."""
    colours = (BLACK, *OKABE_ITO)
    return {p: colours[i % len(colours)] for i, p in enumerate(parts)}
