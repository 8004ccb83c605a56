"""Benchmark of issue 20: does the biped walk what it planned? One JSON line per scenario.

    python -m tools.bench.biped_physics                          # flat, slope, stairs, turn
    python -m tools.bench.biped_physics scenarios/biped_ditch.yaml --set ...
    python -m tools.bench.biped_physics --long 16                # also 16 steps on flat

Each scenario runs through the real runner (MCAP recorded, no Rerun, no pictures); the figures
are read back from result.json (the walked solution's `verification`) and the MCAP (the
state frames' stamps): walked work per step against the plan, the energy account, chatter,
CoP against the planned ZMP (all contact and single support), fell or not, steps walked,
distance to the goal (walk scenarios), the footstep midpoints' distance to the path (planned
and walked, mean and max), the steering's stance-foot error, and the walk's real-time factor
(simulated time over the walk stage's wall time). Targets: walked/planned within 10 %,
CoP-ZMP <= 5 mm mean in single support, no fall, ditch and rough within 0.25 m of the goal,
midpoints within 5 cm of the path on average, real-time factor >= 1.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from bridge.mcap_read import read_frames
from tools.runner import RunOptions, run_scenario

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = [ROOT / "scenarios" / f"biped_{n}.yaml" for n in ("flat", "slope", "stairs", "turn")]


def _mm(x: float | None) -> float | None:
    return None if x is None else round(1e3 * x, 1)


def _pair(d: dict, name: str) -> list[float | None] | None:
    """[mean, max] of `name` in d (walk kinds), rounded to mm."""
    if f"{name}_mean" not in d:
        return None
    return [
        None if d[f"{name}_{k}"] is None else round(d[f"{name}_{k}"], 3) for k in ("mean", "max")
    ]


def _walk_plan(result: dict, name: str) -> list[float | None] | None:
    return _pair(result.get("plan") or {}, name)


def measure(path: Path, sets: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = run_scenario(
            path, RunOptions(out=Path(tmp) / "run", overrides=sets, rerun=False, plots=False)
        )
        result = out.result
        state = result.get("state_topic")
        stamps = [
            f.log_time_ns
            for f in read_frames(out.run_dir / "recording.mcap")
            if f.topic.endswith("/state") and (state is None or f.topic == state)
        ]
    walked = next(s for s in result["solutions"] if s.get("verification"))
    v = walked["verification"]
    e = v.get("energy", {})
    walk_s = result["timing"].get("verify_s") or 0.0
    return {
        "bench": "biped_physics",
        "scenario": path.name,
        "set": sets,
        "passed": v.get("passed"),
        "reason": v.get("reason"),
        "fell": v["fell"],
        "fall_time": v["fall_time"],
        "steps": v["steps"],
        "steps_walked": v.get("steps_walked"),
        "work_walked_J_per_step": round(v["work_per_step"], 3),
        "work_planned_J_per_step": round(v["planned_work_per_step"], 3),
        "work_ratio": round(v["work_per_step"] / v["planned_work_per_step"], 3),
        "energy_residual_share": round(e.get("residual_share", float("nan")), 4),
        "chatter_share": round(v.get("chatter_share", float("nan")), 3),
        "cop_vs_zmp_mm_mean": _mm(v.get("cop_vs_zmp_in_foot_mean")),
        "cop_vs_zmp_single_support_mm_mean": _mm(v.get("cop_vs_zmp_single_support_mean")),
        "cop_vs_zmp_single_support_mm_max": _mm(v.get("cop_vs_zmp_single_support_max")),
        "foot_slip_mm_s": _mm(v.get("foot_slip_mean")),
        "final_distance_to_goal_m": v.get("final_distance_to_goal"),
        "plan_midpoint_deviation_m": _walk_plan(result, "midpoint_deviation"),
        "walked_midpoint_deviation_m": _pair(v, "walked_midpoint_deviation"),
        "steering_stance_error_m": _pair(v.get("steering") or {}, "stance_error"),
        "steps_outside_dataset": (result.get("plan") or {}).get("steps_outside_dataset"),
        "push": v.get("push"),
        "sim_time_s": v["sim_time"],
        "walk_wall_s": round(walk_s, 2),
        "real_time_factor": round(v["sim_time"] / walk_s, 3) if walk_s else None,
        "mcap_span_s": round((max(stamps) - min(stamps)) * 1e-9, 3) if stamps else None,
        "targets": {"work_ratio": 1.1, "cop_single_support_mm": 5.0, "goal_m": 0.25, "rtf": 1.0},
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("scenarios", nargs="*", type=Path)
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--long", type=int, default=0, help="also this many steps on flat")
    args = parser.parse_args()
    for path in args.scenarios or DEFAULT:
        print(json.dumps(measure(path, args.sets)), flush=True)
    if args.long:
        flat = ROOT / "scenarios" / "biped_flat.yaml"
        print(json.dumps(measure(flat, [*args.sets, f"verify.steps={args.long}"])), flush=True)


if __name__ == "__main__":
    main()
