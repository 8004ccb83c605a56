"""The push stage (lecture 20): every ``push.decision_s`` a small GA (`push_ga`) picks the
active robots maximising f = D . (F_1 + ... + F_n); active robots push along their inward
normals, passive ones keep ``push.passive_gap`` off the object. When no active set pushes
towards the goal (gain below ``push.min_gain``) the phase becomes ``reposition``: two robots
move along the expanded boundary to the best pushing pair of places for the current
direction, then close in again. With ``goal.heading`` the object is pushed to the goal first
and then turned in place by a couple of robots. ``at_goal`` ends the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from sim.core.transforms import rot, to_world, wrap
from sim.kinds.swarm.push_ga import choose_active
from sim.kinds.swarm.world import WorldState

if TYPE_CHECKING:  # pragma: no cover
    from sim.kinds.swarm.mission import Mission

#: |sum F| (unit pushes) allowed while the object turns in place at the goal
TURN_IN_PLACE_FORCE = 0.5
#: bound of |sum M| / size for the robots that turn the object in place (only its sign counts)
TURN_MAX_MOMENT = 1e3


@dataclass
class _PushState:
    active: np.ndarray
    next_decision: float = 0.0
    decisions: int = 0
    repositions: int = 0
    movers: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    start_time: float | None = None
    end_time: float | None = None
    turning: bool = False  # turning in place at the goal (only the heading is left)


class Push:
    """Push the captured object to the goal, switching active sets."""

    first_phase = "push"
    phases = ("push", "reposition", "at_goal")

    def __init__(self, m: Mission) -> None:
        self.goal = np.asarray(m.cfg.goal.position, float)
        self.state = _PushState(active=np.zeros(m.n, bool))
        self.active_log: list[dict[str, Any]] = []
        self.distance_log: list[list[float]] = []

    def starts(self, m: Mission, rng: np.random.Generator) -> np.ndarray:
        """Pushing from the start: every robot touching its place at the object's start,
        facing along the inward normal."""
        o_pose = np.asarray(m.cfg.object.start, float)
        c = to_world(o_pose, m.places.centres(m.r))
        nw = m.places.normals @ rot(float(o_pose[2])).T
        heading = np.arctan2(nw[:, 1], nw[:, 0])
        return np.column_stack([c, heading])

    def begin(self, m: Mission, t: float) -> None:
        """The stage starts (from the start, or right after a capture)."""
        m.phase = "push"
        self.state.next_decision = t

    # -- supervision -----------------------------------------------------------------------
    def supervise(self, m: Mission, s: WorldState, gaps: np.ndarray) -> None:
        if m.phase not in ("push", "reposition"):
            return
        t = s.t
        pc = m.cfg.push
        st = self.state
        if st.start_time is None:
            st.start_time = t
        dist = float(np.linalg.norm(self.goal - s.object[:2]))
        turn = self.heading_error(m, float(s.object[2]))
        reach = m.cfg.goal.tolerance
        # turning in place near the goal, with a margin so the turn may drift a little
        in_place = dist <= (2.0 * reach if st.turning else reach)
        st.turning = in_place and abs(turn) > m.cfg.goal.heading_tol
        if dist <= reach and abs(turn) <= m.cfg.goal.heading_tol:
            m.phase = "at_goal"
            st.end_time = t
            st.active[:] = False
            m.stage_done(t)
            extra = "" if m.cfg.goal.heading is None else f", heading error {turn:+.3f} rad"
            m.event(t, f"at the goal (distance {dist:.3f} m{extra})")
            return
        if m.phase == "reposition":
            movers = st.movers
            cap = m.cfg.capture
            err = np.linalg.norm(s.robots[:, :2] - m.world_places(s, 0.0), axis=1)
            near = (1.0 if st.turning else 0.5) * cap.place_tol  # a turning place moves
            if np.all(gaps[movers] < cap.contact_tol) and np.all(err[movers] < near):
                m.phase = "push"
                st.next_decision = t
                m.event(t, "repositioned")
            else:
                return
        if t + 1e-9 < st.next_decision:
            return
        st.next_decision = t + pc.decision_s
        D, F, M = self._push_terms(m, s)
        target, band = 0.0, pc.moment_tol  # net moment within target +- band
        if st.turning:
            # translate first, then turn in place: a couple of robots, little net force, a
            # moment of the right sign of at least turn_moment (the push speed slows the turn
            # near the heading)
            D = np.zeros(2)
            target = math.copysign(0.5 * (pc.turn_moment + TURN_MAX_MOMENT), turn)
            band = 0.5 * (TURN_MAX_MOMENT - pc.turn_moment)
        seed = (m.seed * 7919 + st.decisions) % (2**32)
        choice = choose_active(
            D,
            F,
            M,
            band,
            population=pc.population,
            generations=pc.generations,
            seed=seed,
            moment_target=target,
            max_force=TURN_IN_PLACE_FORCE if st.turning else None,
        )
        st.decisions += 1
        if choice.feasible and (choice.gain >= pc.min_gain or st.turning):
            st.active = choice.active.copy()
        else:
            self._reposition(m, s, D, turn=float(np.sign(turn)) if st.turning else 0.0)

    def heading_error(self, m: Mission, theta: float) -> float:
        """Goal heading minus the object's heading theta, wrapped (0 without a goal heading)."""
        heading = m.cfg.goal.heading
        return 0.0 if heading is None else float(wrap(heading - theta))

    def _push_terms(self, m: Mission, s: WorldState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self.goal - s.object[:2]
        D = d / max(float(np.linalg.norm(d)), 1e-12)
        F = m.places.normals @ rot(float(s.object[2])).T
        M = (
            m.places.points[:, 0] * m.places.normals[:, 1]
            - m.places.points[:, 1] * m.places.normals[:, 0]
        ) / m.scale
        return D, F, M

    def _reposition(self, m: Mission, s: WorldState, D: np.ndarray, turn: float = 0.0) -> None:
        """Move the two robots nearest (along the boundary) to the best pushing pair of places
        for direction D: largest D . (n_a + n_b) with a small net moment, robots fitting; or,
        to turn in place (`turn` = +-1), the pair with the largest moment of that sign whose
        net force is small (a couple)."""
        from sim.kinds.swarm.mission import Places

        th = float(s.object[2])
        D_loc = rot(th).T @ D
        P, N = m.cands.points, m.cands.normals
        gain = N @ D_loc
        moment = (P[:, 0] * N[:, 1] - P[:, 1] * N[:, 0]) / m.scale
        C = P - N * m.r
        ia, ib = np.triu_indices(len(P), 1)
        min_gap = 2 * m.r + m.cfg.placement.clearance
        fits = np.linalg.norm(C[ia] - C[ib], axis=1) >= min_gap
        if turn:
            net = np.linalg.norm(N[ia] + N[ib], axis=1)
            ok = fits & (net <= TURN_IN_PLACE_FORCE)
            score = np.where(ok, turn * (moment[ia] + moment[ib]), -np.inf)
        else:
            ok = fits & (np.abs(moment[ia] + moment[ib]) <= m.cfg.push.moment_tol)
            score = np.where(ok, gain[ia] + gain[ib], -np.inf)
        best = int(np.argmax(score))
        new = np.array([ia[best], ib[best]])
        cur = m.places.centres(m.r)
        cost = np.linalg.norm(cur[:, None] - C[new][None], axis=-1)
        rows, cols = linear_sum_assignment(cost)
        movers = np.zeros(m.n, bool)
        pts, nrm = m.places.points.copy(), m.places.normals.copy()
        for r_, c_ in zip(rows, cols, strict=True):
            pts[r_], nrm[r_] = P[new[c_]], N[new[c_]]
            movers[r_] = True
        # robots staying whose place now clashes with a new one move to the nearest free place
        for i in np.flatnonzero(~movers):
            taken = pts[movers] - nrm[movers] * m.r
            ci = pts[i] - nrm[i] * m.r
            if np.min(np.linalg.norm(taken - ci, axis=1)) < min_gap:
                others = np.delete(np.arange(m.n), i)
                occ = pts[others] - nrm[others] * m.r
                free = np.min(np.linalg.norm(C[:, None] - occ[None], axis=-1), axis=1) >= min_gap
                if free.any():
                    j = int(np.argmin(np.where(free, np.linalg.norm(C - ci, axis=1), np.inf)))
                    pts[i], nrm[i] = P[j], N[j]
                    movers[i] = True
        m.places = Places(pts, nrm)
        st = self.state
        st.movers = movers
        st.active[:] = False
        st.repositions += 1
        m.phase = "reposition"
        m.event(s.t, f"reposition robots {np.flatnonzero(movers).tolist()}")

    # -- tasks -----------------------------------------------------------------------------
    def tasks(self, m: Mission, s: WorldState) -> list[dict[str, Any]]:
        cap = m.cfg.capture
        margin = m.cfg.placement.margin
        st = self.state
        R = rot(float(s.object[2]))
        normals_w = m.places.normals @ R.T
        standby = m.world_places(s, margin)
        pressed = m.world_places(s, -cap.press)
        touching = m.world_places(s, 0.0)
        passive = m.world_places(s, m.cfg.push.passive_gap)
        tasks: list[dict[str, Any]] = []
        for i in range(m.n):
            if m.phase == "push":
                if st.active[i]:
                    t = m.task("push", touching[i], s, speed=self._push_speed(m, s))
                    t["direction"] = [float(v) for v in normals_w[i]]
                    tasks.append(t)
                else:
                    tasks.append(m.task("hold", passive[i], s))
            elif m.phase == "reposition":
                if st.movers[i]:
                    here = np.linalg.norm(s.robots[i, :2] - standby[i])
                    local = (s.robots[i, :2] - s.object[:2]) @ R
                    out = m.outline.signed_distance(local[None])[0] - m.r
                    # closing in only from the own standby place, else round the object
                    if here < cap.place_tol or (out < margin and self._facing(m, s, i)):
                        tasks.append(m.task("press", pressed[i], s, speed=cap.close_speed))
                    else:
                        tasks.append(m.task("go", standby[i], s))
                else:
                    tasks.append(m.task("hold", passive[i], s))
            else:
                tasks.append(m.task("stop", s.robots[i, :2], s))
        return tasks

    def _facing(self, m: Mission, s: WorldState, i: int) -> bool:
        """Whether robot i is already in front of its new place (within the place's normal
        strip), so that it can close in straight."""
        c = m.world_places(s, 0.0)[i]
        n = m.places.normals[i] @ rot(float(s.object[2])).T
        rel = s.robots[i, :2] - c
        along = -float(rel @ n)
        lateral = abs(float(rel[0] * n[1] - rel[1] * n[0]))
        return along > -1e-3 and lateral < 0.5 * m.cfg.capture.place_tol

    def _push_speed(self, m: Mission, s: WorldState) -> float:
        """Full push speed far from the goal, slowing within half a metre (or within half a
        radian of the goal heading when turning in place), but never below the speed at which
        one robot's drive force just overcomes the ground friction."""
        dist = float(np.linalg.norm(self.goal - s.object[:2]))
        v = m.cfg.push.push_speed
        v_min = min(v, m.world.friction_force / m.drive.c_lin + 0.05)
        if dist <= m.cfg.goal.tolerance:  # turning in place: the heading sets the pace
            turn = abs(self.heading_error(m, float(s.object[2])))
            return max(v * float(np.clip(turn / 0.5, 0.0, 1.0)), v_min)
        return max(v * float(np.clip(dist / 0.5, 0.0, 1.0)), v_min)

    # -- records and summary -----------------------------------------------------------------
    def record(self, m: Mission, s: WorldState, rec: dict[str, Any]) -> None:
        if m.phase == "push":  # which robots push now (none outside the push phase)
            for i, robot in enumerate(rec["robots"]):
                robot["active"] = bool(self.state.active[i])
        rec["distance_to_goal"] = float(np.linalg.norm(self.goal - s.object[:2]))
        active = [i for i in range(m.n) if rec["robots"][i]["active"]]
        rec["active_set"] = int(sum(1 << i for i in active))  # bit i: robot r<i> pushes
        if not self.active_log or self.active_log[-1]["active"] != active:
            self.active_log.append({"t": s.t, "active": active})
        if m.step % round(1.0 / m.world.dt) == 0:
            self.distance_log.append([s.t, rec["distance_to_goal"]])

    def summary(self, m: Mission, t_end: float) -> dict[str, Any]:
        last = m.records[-1] if m.records else None
        dist = last["distance_to_goal"] if last else math.inf
        st = self.state
        reached = st.end_time is not None
        t0 = st.start_time
        heading = m.cfg.goal.heading
        return {
            "reached": reached,
            "final_distance": float(dist),
            "goal_tolerance": m.cfg.goal.tolerance,
            **(
                {"heading_error": float(wrap(heading - last["object"]["pose"][2]))}
                if heading is not None and last
                else {}
            ),
            "push_time": (st.end_time - t0) if reached and t0 is not None else None,
            "total_time": st.end_time if reached else t_end,
            "decisions": st.decisions,
            "repositions": st.repositions,
            "active_sets": self.active_log,
            "distance_to_goal": self.distance_log + ([[t_end, float(dist)]] if last else []),
        }

    def failure(self, m: Mission, t_end: float) -> str | None:
        if self.state.end_time is not None:
            return None
        if self.state.start_time is None:
            return "the push never started"
        last = m.records[-1] if m.records else None
        dist = last["distance_to_goal"] if last else math.inf
        return (
            f"the object was not pushed to the goal: {dist:.2f} m from it after {t_end:.1f} s "
            f"(tolerance {m.cfg.goal.tolerance:g} m)"
        )
