"""``python -m hislo.agents.cli``."""

import sys

from hislo.agents.cli import main

sys.exit(main())
