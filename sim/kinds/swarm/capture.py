"""The capture stage (lecture 20): ``approach`` (each robot drives to its place on the expanded
boundary, the object boundary offset by ``placement.margin``, tracking the moving object),
then ``close_in`` (all press onto their contact places), ``captured`` once every robot has
touched for ``capture.hold_s`` (the object's own drive is switched off)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from sim.kinds.swarm.world import WorldState

if TYPE_CHECKING:  # pragma: no cover
    from sim.kinds.swarm.mission import Mission


class Capture:
    """Approach, close in, hold: the robots capture the moving object."""

    first_phase = "approach"
    phases = ("approach", "close_in", "captured")

    def __init__(self, m: Mission) -> None:
        self.contact_since: float | None = None

    def starts(self, m: Mission, rng: np.random.Generator) -> np.ndarray:
        return m.assigned_starts(rng)

    def begin(self, m: Mission, t: float) -> None:
        m.phase = self.first_phase

    def supervise(self, m: Mission, s: WorldState, gaps: np.ndarray) -> None:
        t = s.t
        cap = m.cfg.capture
        if m.phase == "approach":
            standby = m.world_places(s, m.cfg.placement.margin)
            err = np.linalg.norm(s.robots[:, :2] - standby, axis=1)
            if np.all(err < cap.place_tol) or t >= cap.approach_timeout:
                why = "all on the expanded boundary" if np.all(err < cap.place_tol) else "timeout"
                m.phase = "close_in"
                m.event(t, f"close in ({why})")
        elif m.phase == "close_in":
            if np.all(gaps < cap.contact_tol):
                if self.contact_since is None:
                    self.contact_since = t
                if t - self.contact_since >= cap.hold_s - 1e-9:
                    m.capture_time = t
                    m.world.release_object()
                    m.phase = "captured"
                    m.event(t, f"captured at t = {t:.2f} s")
                    m.stage_done(t)
            else:
                self.contact_since = None

    def tasks(self, m: Mission, s: WorldState) -> list[dict[str, Any]]:
        if m.phase == "approach":
            standby = m.world_places(s, m.cfg.placement.margin)
            return [m.task("go", standby[i], s) for i in range(m.n)]
        pressed = m.world_places(s, -m.cfg.capture.press)
        return [m.task("press", pressed[i], s, speed=m.cfg.capture.close_speed) for i in range(m.n)]

    def record(self, m: Mission, s: WorldState, rec: dict[str, Any]) -> None:
        return None

    def summary(self, m: Mission, t_end: float) -> dict[str, Any]:
        return {}

    def failure(self, m: Mission, t_end: float) -> str | None:
        if m.capture_time is not None:
            return None
        return f"the object was not captured within {t_end:.1f} s (phase {m.phase})"
