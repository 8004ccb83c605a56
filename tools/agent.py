"""An example external controller: drives the robots of lock-step runs over Zenoh.

    python -m tools.agent scenarios/swarm_capture.yaml --connect tcp/127.0.0.1:7447

It answers every observation on `cosim/<run_id>/cosim/obs` (any run, or only `--run`) with the
actions of the controller the scenario's kind has built in (`Kind.agent_policy`), so a run
whose scenario asks for lock-step (`controller: {kind: zenoh}`) gives the same result.json as
one with the built-in controller. Replace the policy with your own to drive the robots
differently; the observation and action are described by the kind's JSON Schemas
(`config.lockstep().observation_schema` / `.action_schema`).
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from typing import Annotated

import typer

from bridge.zenoh_cosim import AgentClient
from bridge.zenoh_session import ZenohSessionError, open_client

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)


@app.command()
def main(
    scenario: Annotated[Path, typer.Argument(help="the scenario the runs use")],
    connect: Annotated[str, typer.Option(help="router endpoint")] = "tcp/127.0.0.1:7447",
    run: Annotated[str | None, typer.Option(help="answer only this run id")] = None,
    agent: Annotated[
        str | None, typer.Option(help="agent name (default: the scenario's controller.agent)")
    ] = None,
    zenoh_config: Annotated[Path | None, typer.Option(help="Zenoh JSON5 config")] = None,
) -> None:
    """Drive the robots of lock-step runs until Ctrl-C."""
    from sim.core import registry
    from sim.core.scenario import ScenarioError, load_scenario

    try:
        config = load_scenario(scenario)
    except ScenarioError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None
    kind = registry.kind_class(config.kind)(config)
    if kind.agent_policy() is None:
        typer.echo(f"kind {config.kind!r} has no built-in controller to run remotely", err=True)
        raise typer.Exit(2)
    spec = config.lockstep()
    agent = agent or (spec.agent if spec is not None else "agent")
    try:
        opened = open_client(connect, zenoh_config)
    except ZenohSessionError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(2) from None
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    client = AgentClient(opened.session, run, agent, make_policy=kind.agent_policy)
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
