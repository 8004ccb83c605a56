"""Episodes of `tools.gym` environments recorded as normal run folders (`record="DIR"`).

Each episode becomes `DIR/<scenario>-<UTC stamp>-p<pid>-ep<NNNN>/` (made as `.partial` and
renamed when the episode ends) with what `cosim run` writes for one simulated solution:
`scenario.yaml`, `result.json` (the solution with its `verification`, the verdict, and an
`episode` block: steps, return, terminated, truncated), `recording.mcap` and, unless
`record_rerun=False`, `recording.rrd`. So `cosim replay`, `cosim inspect` and the viewers
work on episodes. The recorded scenario asks for lock-step (the episode's actions came from
outside), so `cosim replay --verify` would need the agent that drove it.
"""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from bridge.mcap_sink import McapSink
from bridge.rerun_process import RerunProcessSink
from bridge.sink import FanOut, Sink
from sim.core.frames import Frame
from sim.core.kind import Kind, Simulated
from sim.core.scenario import dump_scenario
from sim.core.verdict import verdict_of


class EpisodeRecorder:
    """Opens a run folder and its sinks per episode; `write` takes the episode's frames
    (from the simulation's thread), `finish` writes result.json and renames the folder."""

    def __init__(
        self, root: str | Path, config: Any, solution: dict[str, Any], rerun: bool
    ) -> None:
        self.root = Path(root)
        self.config, self.solution, self.rerun = config, solution, rerun
        self.kind: Kind | None = None
        self.count = 0
        self.out: FanOut | None = None
        self.work_dir: Path | None = None
        self.run_id = ""

    def start(self, kind: Kind) -> None:
        """A new episode's folder, its sinks, the views and the static frames."""
        from tools.runner import cosim_version

        self.abort()
        self.kind = kind
        self.count += 1
        stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
        self.run_id = f"{self.config.name}-{stamp}-p{os.getpid()}-ep{self.count:04d}"
        self.work_dir = self.root / f"{self.run_id}.partial"
        self.work_dir.mkdir(parents=True)
        text = dump_scenario(self.config)
        (self.work_dir / "scenario.yaml").write_text(text)
        facts = json.dumps(kind.describe(), indent=1, sort_keys=True).encode()
        meta = {"scenario": self.config.name, "kind": self.config.kind}
        meta |= {"seed": str(self.config.seed), "version": cosim_version(), "run_id": self.run_id}
        attachments = {"scenario.yaml": text.encode(), "object.json": facts}
        sinks: list[Sink] = [
            McapSink(self.work_dir / "recording.mcap", metadata=meta, attachments=attachments)
        ]
        if self.rerun:
            sinks.append(
                RerunProcessSink(self.work_dir / "recording.rrd", recording_id=self.run_id)
            )
        self.out = FanOut(sinks)
        self.out.write(Frame("/views", "cosim.Views", 0, kind.views().to_json()))
        for frame in kind.static_frames():
            self.out.write(frame)

    def write(self, frame: Frame) -> None:
        if self.out is not None:
            self.out.write(frame)

    def finish(self, sim: Simulated, episode: dict[str, Any]) -> Path:
        """The episode ended: its last frames, result.json, the folder renamed; its path."""
        from tools.runner import cosim_version

        assert self.out is not None and self.work_dir is not None and self.kind is not None
        for frame in sim.frames:
            self.out.write(frame)
        self.out.end()
        self.out.close()
        self.out = None
        solution = self.solution | {"verification": sim.summary | {"t_start": 0.0}}
        c = self.config
        result: dict[str, Any] = {
            "scenario": c.name,
            "kind": c.kind,
            "seed": c.seed,
            "version": cosim_version(),
            "status": "ok",
            "verdict": verdict_of([solution]),
        }
        problem = self.kind.problem
        if problem is not None:
            result["objectives"] = [
                {"name": o.name, "sense": o.sense, "unit": o.unit, "label": o.label or o.name}
                for o in problem.objectives
            ]
        result |= self.kind.describe() | {"solutions": [solution], "episode": episode}
        (self.work_dir / "result.json").write_text(json.dumps(result, indent=1))
        final = self.work_dir.with_name(self.run_id)
        os.replace(self.work_dir, final)
        self.work_dir = None
        return final

    def abort(self) -> None:
        """An episode cut short (reset, close): its sinks closed, the folder left `.partial`
        with `"status": "interrupted"`."""
        if self.out is not None:
            self.out.hurry()
            self.out.close()
            self.out = None
        if self.work_dir is not None:
            status = {"scenario": self.config.name, "status": "interrupted"}
            (self.work_dir / "result.json").write_text(json.dumps(status))
            self.work_dir = None
