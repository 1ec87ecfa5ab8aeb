"""Training, baseline policies, evaluation, and the ``hislo`` command line.

Nothing here imports torch or gymnasium at import time, so the command line's physics and data
subcommands work without them.
"""
