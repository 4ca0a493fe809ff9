"""``wmm scenarios`` and ``wmm info``: what is registered, and a scenario's terms."""

from __future__ import annotations

import click
import numpy as np

from wmm import registry
from wmm import scenarios as scenarios_mod


@click.command("scenarios")
def list_scenarios() -> None:
    """List the registered scenarios (and the laws and plants by name)."""
    for name in scenarios_mod.names():
        scenario = scenarios_mod.get(name)
        click.echo(f"{name:<20} {scenario.description} ({scenario.duration:g} s)")
    click.echo(f"laws: {', '.join(registry.names('controllers'))}")
    click.echo(f"plants: {', '.join(registry.names('plants'))}")


@click.command()
@click.option("--scenario", default="paper-line", show_default=True,
              type=click.Choice(scenarios_mod.names()))
def info(scenario: str) -> None:
    """Print the model's terms at a scenario's initial state."""
    from wmm import paper
    from wmm.dynamics import State, terms

    setup = scenarios_mod.get(scenario).setup()
    robot = setup.robot
    state = State(robot, setup.q0, setup.nu0)
    tasks = setup.tasks.bind(robot, setup.trajectory).compute(state, 0.0)
    with np.printoptions(precision=4, suppress=True, linewidth=120):
        click.echo(f"robot {robot.name}: nq={robot.nq} nv={robot.nv} nu={robot.nu_size}")
        click.echo(f"qp0 = {paper.paper_from_q(robot, setup.q0)}")
        click.echo(f"S (native) =\n{robot.S()}")
        click.echo(f"Hbar =\n{terms.mass_matrix(state)}\nGbar = {terms.gravity(state)}")
        click.echo(f"task rows {list(setup.tasks.labels)}\nx = {tasks.value}\nJ =\n"
                   f"{tasks.jacobian}")
        if tasks.jacobian.shape[0] == tasks.jacobian.shape[1]:
            click.echo(f"det J = {np.linalg.det(tasks.jacobian):.6g}")
