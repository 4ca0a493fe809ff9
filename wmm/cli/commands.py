"""The ``wmm`` click group and its commands (each in a module of its own).

Bad input never shows a traceback: every option is checked, and a bad one ends with a
one-line message and exit code 2. A run that stops early saves what it recorded, says why
in one line and exits with code 1.
"""

from __future__ import annotations

import click

from wmm._version import __version__
from wmm.cli.info import info, list_scenarios
from wmm.cli.options import install_signal_handlers
from wmm.cli.simulate import CONTROLLER_NAMES, simulate
from wmm.cli.studies import sweep, sweep_report
from wmm.cli.tables import comparison_table, effort_line, slip_table, summary_table
from wmm.cli.views import animate, view


@click.group()
@click.version_option(__version__, prog_name="wmm")
def main() -> None:
    """Computed-torque control of wheeled mobile manipulators, on Pinocchio."""
    install_signal_handlers()


for _command in (simulate, animate, view, info, list_scenarios, sweep, sweep_report):
    main.add_command(_command)

__all__ = ["CONTROLLER_NAMES", "comparison_table", "effort_line", "install_signal_handlers",
           "main", "slip_table", "summary_table"]
