"""An example external controller: drives the swarm robots of runs in lock step over Zenoh.

    python -m tools.swarm_agent scenarios/swarm_capture.yaml --connect tcp/127.0.0.1:7447

It answers every observation on `cosim/<run_id>/cosim/obs` (any run, or only `--run`) with the
wheel speeds of the same projective planner the simulation has built in, so a run whose
scenario says `controller: {kind: zenoh}` gives the same result.json as the built-in
controller. Replace `policy` with your own to drive the robots differently; the observation
is `sim.kinds.swarm.mission.Mission.observation` (robots' poses, velocities and tasks, the object,
the obstacles), the answer `{"wheels": {robot_id: [w1, w2]}, "avoidances": n}`.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from bridge.zenoh_cosim import AgentClient
from bridge.zenoh_session import ZenohSessionError, open_client

Policy = Callable[[int, float, dict[str, Any]], dict[str, Any]]


def projective_policy(config: Any) -> Policy:
    """The built-in planner of `config` (a swarm scenario) as a lock-step policy."""
    from sim.kinds.swarm.diffdrive import DiffDrive
    from sim.kinds.swarm.planning import ProjectiveController

    planner = ProjectiveController(
        DiffDrive.from_config(config.robots), config.planning, config.object.vertices
    )

    def policy(step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
        return {"wheels": planner(step, t, obs), "avoidances": planner.avoidances}

    return policy


app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)


@app.command()
def main(
    scenario: Annotated[Path, typer.Argument(help="the swarm scenario the runs use")],
    connect: Annotated[str, typer.Option(help="router endpoint")] = "tcp/127.0.0.1:7447",
    run: Annotated[str | None, typer.Option(help="answer only this run id")] = None,
    agent: Annotated[str, typer.Option(help="agent name (controller.agent)")] = "swarm",
    zenoh_config: Annotated[Path | None, typer.Option(help="Zenoh JSON5 config")] = None,
) -> None:
    """Drive the robots of lock-step runs until Ctrl-C."""
    from sim.core.scenario import ScenarioError, load_scenario

    try:
        config = load_scenario(scenario)
    except ScenarioError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None
    try:
        opened = open_client(connect, zenoh_config)
    except ZenohSessionError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    client = AgentClient(opened.session, run, agent, make_policy=lambda: projective_policy(config))
    typer.echo(f"agent {agent!r} answering cosim/{run or '*'}/cosim/obs (Ctrl-C to stop)", err=True)
    try:
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        client.close()
        opened.close()
    typer.echo(f"answered {client.steps_answered} steps of {len(client.steps)} runs", err=True)


if __name__ == "__main__":
    app()
