"""An example external controller: drives the swarm robots of runs in lock step over Zenoh.

    python -m tools.swarm_agent scenarios/swarm_capture.yaml --connect tcp/127.0.0.1:7447

It answers every observation on `cosim/<run_id>/cosim/obs` (any run, or only `--run`) with the
wheel speeds of the same projective planner the simulation has built in, so a run whose
scenario says `controller: {kind: zenoh}` gives the same result.json as the built-in
controller. Replace `policy` with your own to drive the robots differently; the observation
is `sim.swarm_mission.Mission.observation` (robots' poses, velocities and tasks, the object,
the obstacles), the answer `{"wheels": {robot_id: [w1, w2]}, "avoidances": n}`.
"""

from __future__ import annotations

import contextlib
import json
import signal
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
import zenoh

from bridge import zenoh_wire
from bridge.zenoh_cosim import act_key
from bridge.zenoh_session import ZenohSessionError, open_client

Policy = Callable[[int, float, dict[str, Any]], dict[str, Any]]


def projective_policy(config: Any) -> Policy:
    """The built-in planner of `config` (a swarm scenario) as a lock-step policy."""
    from sim.diffdrive import DiffDrive
    from sim.swarm_planning import ProjectiveController

    planner = ProjectiveController(
        DiffDrive.from_config(config.robots), config.planning, config.object.vertices
    )

    def policy(step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
        return {"wheels": planner(step, t, obs), "avoidances": planner.avoidances}

    return policy


class SwarmAgent:
    """Answers observations of every run (or of `run_id`) with a fresh policy per run, so
    planner state never leaks from one run to the next."""

    def __init__(
        self,
        session: zenoh.Session,
        make_policy: Callable[[], Policy],
        agent: str = "swarm",
        run_id: str | None = None,
    ) -> None:
        self.session = session
        self.agent = zenoh_wire.check_run_id(agent)
        self.make_policy = make_policy
        self.policies: dict[str, Policy] = {}
        self.steps: dict[str, int] = {}
        self.errors: list[str] = []
        run = zenoh_wire.check_run_id(run_id) if run_id else "*"
        self._subscriber = session.declare_subscriber(
            f"{zenoh_wire.PREFIX}/{run}/cosim/obs", self._on_obs
        )

    def _on_obs(self, sample: zenoh.Sample) -> None:
        run_id = str(sample.key_expr).split("/")[1]
        try:
            message = json.loads(sample.payload.to_bytes())
            if message["step"] == 0 or run_id not in self.policies:
                self.policies[run_id] = self.make_policy()  # a new simulation starts
            action = self.policies[run_id](message["step"], message["t"], message["obs"])
            if action is None:
                return  # the policy chose not to answer
            reply = json.dumps({"step": message["step"], "action": action}, allow_nan=False)
            self.session.put(
                act_key(run_id, self.agent),
                reply.encode(),
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
            self.steps[run_id] = self.steps.get(run_id, 0) + 1
        except Exception as exc:  # shows up as a timeout on the simulation side
            self.errors.append(f"{run_id}: {type(exc).__name__}: {exc}")

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._subscriber.undeclare()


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
    from sim.scenario import ScenarioError, load_scenario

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
    client = SwarmAgent(opened.session, lambda: projective_policy(config), agent, run)
    typer.echo(f"agent {agent!r} answering cosim/{run or '*'}/cosim/obs (Ctrl-C to stop)", err=True)
    try:
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        client.close()
        opened.close()
    typer.echo(f"answered {sum(client.steps.values())} steps of {len(client.steps)} runs", err=True)


if __name__ == "__main__":
    app()
