"""The run's pictures drawn by a process of its own (tools.pictures): the same files as
drawing them in the run's process, the kind that does not pickle drawn in the run, a failed
child named in the run's error."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from sim.core.scenario import load_scenario
from sim.kinds.grasp.kind import GraspKind
from tools import pictures
from tools.runner import RunOptions, run_config

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ["ga.population=16", "ga.generations=4", "refine.solutions=1", "verify.solutions=1"]
PNG = b"\x89PNG"


def _config():
    return load_scenario(ROOT / "scenarios" / "grasp_form_rectangle.yaml", SMOKE)


def test_serve_draws_the_early_picture_then_the_late_ones(tmp_path: Path) -> None:
    kind = GraspKind(_config())
    history = [
        {"generation": g, "best": {"moment_sum": 1.0 / g, "angle_sum": 2.0 / g}, "hypervolume": g}
        for g in range(1, 6)
    ]
    early = io.BytesIO(pictures.packed(("early", list(kind.problem.objectives), history)))
    pictures.serve(early, "grasp", tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["convergence.png"]
    sol = {
        "objectives": {"moment_sum": 0.1, "angle_sum": 0.2},
        "feasible": True,
        "stage": "ga",
        "contacts": [
            {"point": [0.05, -0.05], "normal": [0.0, 1.0]},
            {"point": [-0.05, 0.05], "normal": [0.0, -1.0]},
            {"point": [-0.1, 0.025], "normal": [1.0, 0.0]},
            {"point": [0.1, -0.025], "normal": [-1.0, 0.0]},
        ],
        "verification": {"passed": True, "max_displacement": 0.0, "max_rotation": 0.0},
    }
    late = io.BytesIO(pictures.packed(("late", kind, [sol], history)))
    pictures.serve(late, "grasp", tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["convergence.png", "grasps.png", "pareto.png"]
    assert all((tmp_path / n).read_bytes()[:4] == PNG for n in names)


@pytest.mark.slow
def test_a_run_gets_every_picture_from_the_child(tmp_path: Path) -> None:
    """Drawn by the child: the files a run drew in its own process."""
    out = run_config(_config(), RunOptions(out=tmp_path / "r", mcap=False, rerun=False))
    for name in ("pareto.png", "convergence.png", "grasps.png"):
        assert (out.run_dir / name).read_bytes()[:4] == PNG, name
    assert out.result["timing"]["plots_s"] >= 0


class _Unpicklable(GraspKind):
    """A kind holding something that does not pickle (a lock), drawn in the run's process."""

    def __init__(self, config) -> None:
        super().__init__(config)
        import threading

        self.lock = threading.Lock()
        self.drawn_here = False

    def figures(self, run_dir, solutions, history) -> None:
        self.drawn_here = True
        super().figures(run_dir, solutions, history)


@pytest.mark.slow
def test_a_kind_that_does_not_pickle_is_drawn_in_the_run(tmp_path: Path) -> None:
    cfg = _config()
    kind = _Unpicklable(cfg)
    out = run_config(cfg, RunOptions(out=tmp_path / "r", mcap=False, rerun=False, kind=kind))
    assert kind.drawn_here
    for name in ("pareto.png", "convergence.png", "grasps.png"):
        assert (out.run_dir / name).read_bytes()[:4] == PNG, name


def test_a_failed_child_fails_the_run_with_its_last_words(tmp_path: Path) -> None:
    beside = pictures.PicturesBeside("no_such_kind", tmp_path)
    try:
        with pytest.raises(RuntimeError, match=r"pictures' process failed: .*no_such_kind"):
            beside.late(GraspKind(_config()), [], [], lambda *a: None)
    finally:
        beside.close()
