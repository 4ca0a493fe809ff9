"""Command-line interface: ``wmm info | simulate | ...``."""

from __future__ import annotations

import click
import numpy as np

PAPER_Q0 = (0.0, -1.0, np.pi / 2, np.pi / 4, np.pi / 4, np.pi / 3)


@click.group()
def main() -> None:
    """Computed-torque control of wheeled mobile manipulators, on Pinocchio."""


@main.command()
def info() -> None:
    """Print the model's terms at the paper's initial state."""
    import wmm

    robot = wmm.paper_robot()
    q = robot.q_from_paper(PAPER_Q0)
    nu = np.zeros(robot.nu_size)
    dyn = robot.reduced_dynamics(q, nu)
    task = robot.task(q, nu)
    with np.printoptions(precision=4, suppress=True, linewidth=120):
        click.echo(f"robot {robot.name}: nq={robot.nq} nv={robot.nv} nu={robot.nu_size}")
        click.echo(f"qp0 = {np.array(PAPER_Q0)}")
        click.echo(f"S (native) =\n{robot.S()}")
        click.echo(f"Hbar =\n{dyn.H}\nGbar = {dyn.G}")
        click.echo(f"x = {task.x}\nJ =\n{task.J}\ndet J = {np.linalg.det(task.J):.6g}")
