"""``python -m wmm``: the ``wmm`` command line."""

from wmm.cli import run

run()
