"""Benchmark of issue 2: the rectangle form-closure run, GA throughput, recording overhead.

    python -m tools.bench.grasp_form            # prints one JSON line

Figures: wall time of `cosim run` (fresh process, 64 boundary points, population 100,
200 generations); candidate evaluations/s of the vectorised objective alone and inside
NSGA-II; the same NSGA-II with a plain per-individual Python objective; the run's wall
time with MCAP + Rerun recording against without; and the wall time of one Exudyn
verification (`verify_grasp`) of a form-closure pinwheel on the rectangle and of a
frictional grasp on a triangle (median of 3, after a warm-up).
"""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from optim.ga import run_ga
from optim.operators import random_k_ones
from sim.core.problem import Evaluation
from sim.core.scenario import load_scenario
from sim.kinds.grasp.problem import GraspProblem
from sim.kinds.grasp.verify import VerifySettings, verify_grasp
from tools.runner import RunOptions, run_config

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "grasp_form_rectangle.yaml"
BUDGET = ["boundary_points=64", "ga.population=100", "ga.generations=200"]


class PlainPythonProblem(GraspProblem):
    """The same objectives and constraints, one individual at a time in plain Python."""

    def evaluate(self, X: np.ndarray) -> Evaluation:
        rows_f, rows_g = [], []
        pts, nrm = self.boundary.points.tolist(), self.boundary.normals.tolist()
        cx, cy = (float(v) for v in self.centroid)
        for x in np.asarray(X, dtype=bool):
            idx = [i for i, b in enumerate(x) if b]
            P = [pts[i] for i in idx]
            N = [nrm[i] for i in idx]
            m = [(p[0] - cx) * n[1] - (p[1] - cy) * n[0] for p, n in zip(P, N, strict=True)]
            ang = 0.0
            for p, n in zip(P, N, strict=True):
                rx, ry = cx - p[0], cy - p[1]
                ang += math.atan2(abs(rx * n[1] - ry * n[0]), n[0] * rx + n[1] * ry)
            k = len(P)
            area = 0.5 * abs(
                sum(P[i][0] * P[(i + 1) % k][1] - P[(i + 1) % k][0] * P[i][1] for i in range(k))
            )
            dmin = min(math.dist(P[i], P[j]) for i in range(k) for j in range(i + 1, k))
            angs = sorted(math.atan2(n[1], n[0]) for n in N)
            gaps = [angs[i + 1] - angs[i] for i in range(k - 1)] + [
                angs[0] + 2 * math.pi - angs[-1]
            ]
            tol = self.moment_tol
            n_ccw = sum(v > tol for v in m)
            n_cw = sum(v < -tol for v in m)
            W = np.array([[n[0], n[1], mi / self.scale] for n, mi in zip(N, m, strict=True)])
            from sim.core.closure import closure_margin

            closure = float(closure_margin(W[None])[0]) + self.margin
            rows_f.append([sum(abs(v) for v in m), ang])
            rows_g.append(
                [
                    self.spacing - dmin,
                    self.min_area - area,
                    abs(n_ccw - n_cw),
                    max(gaps) - (math.pi - 1e-6),
                    closure,
                ]
            )
        return Evaluation(F=np.array(rows_f), G=np.array(rows_g))


def _time(fn, repeat: int = 3) -> float:
    samples = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return statistics.median(samples)


def verify_times_ms() -> tuple[float, float]:
    """(pinwheel, friction triangle) ms per `verify_grasp`, median of 3 after a warm-up."""
    rect = np.array([[-0.1, -0.05], [0.1, -0.05], [0.1, 0.05], [-0.1, 0.05]])
    pin_p = np.array([[0.05, -0.05], [-0.05, 0.05], [-0.1, 0.025], [0.1, -0.025]])
    pin_n = np.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]])
    tri = np.array([[0.0, 0.0], [0.2, 0.0], [0.1, 0.1 * math.sqrt(3)]])
    edges = np.roll(tri, -1, axis=0) - tri
    tri_p = 0.5 * (tri + np.roll(tri, -1, axis=0))
    tri_n = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / 0.2

    def pinwheel():
        verify_grasp(rect, np.zeros(2), pin_p, pin_n, None, VerifySettings(force=1.0, torque=0.1))

    def triangle():
        s = VerifySettings(force=1.0, torque=0.05)
        verify_grasp(tri, tri.mean(axis=0), tri_p, tri_n, 0.5, s)

    pinwheel()  # warm: imports, the first Exudyn system
    return _time(pinwheel) * 1e3, _time(triangle) * 1e3


def main() -> None:
    verify_pin_ms, verify_tri_ms = verify_times_ms()
    cfg = load_scenario(SCENARIO, BUDGET)
    problem = GraspProblem(cfg)
    X = random_k_ones(100, problem.n_var, problem.k_ones, np.random.default_rng(0))

    def eval_vec():
        for _ in range(200):
            problem.evaluate(X)

    eval_rate = 200 * 100 / _time(eval_vec)
    ga_s = _time(lambda: run_ga(problem, population=100, generations=200, seed=cfg.seed))
    plain = PlainPythonProblem(cfg)
    plain_eval_rate = 20 * 100 / _time(lambda: [plain.evaluate(X) for _ in range(20)])
    np.testing.assert_allclose(plain.evaluate(X).F, problem.evaluate(X).F)
    np.testing.assert_allclose(plain.evaluate(X).G, problem.evaluate(X).G, atol=1e-12)
    plain_ga_s = _time(
        lambda: run_ga(plain, population=100, generations=200, seed=cfg.seed), repeat=1
    )

    def run(mcap: bool, rerun: bool) -> float:
        with tempfile.TemporaryDirectory() as tmp:
            opts = RunOptions(out=Path(tmp) / "r", mcap=mcap, rerun=rerun, plots=False)
            t = time.perf_counter()
            run_config(cfg, opts)
            return time.perf_counter() - t

    rec_on = statistics.median(run(True, True) for _ in range(3))
    rec_off = statistics.median(run(False, False) for _ in range(3))

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "tools.cli", "run", str(SCENARIO), "--out", f"{tmp}/r"]
        cmd += [f"--set={b}" for b in BUDGET]
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
        cli_s = time.perf_counter() - t

    print(
        json.dumps(
            {
                "bench": "grasp_form_rectangle",
                "cli_wall_s": round(cli_s, 2),
                "target_cli_wall_s": 10,
                "eval_per_s_vectorised": round(eval_rate),
                "eval_per_s_in_nsga2": round(200 * 100 / ga_s),
                "target_eval_per_s": 100_000,
                "ga_s": round(ga_s, 3),
                "eval_per_s_plain_python": round(plain_eval_rate),
                "eval_speedup_vectorised_vs_plain": round(eval_rate / plain_eval_rate, 1),
                "ga_s_plain_python": round(plain_ga_s, 3),
                "ga_speedup_vectorised_vs_plain": round(plain_ga_s / ga_s, 2),
                "run_s_recording_on": round(rec_on, 3),
                "run_s_recording_off": round(rec_off, 3),
                "recording_overhead": round(rec_on / rec_off, 3),
                "target_recording_overhead": 1.2,
                "verify_ms_form_pinwheel": round(verify_pin_ms, 1),
                "verify_ms_friction_triangle": round(verify_tri_ms, 1),
                "target_verify_ms": 1000,
            }
        )
    )


if __name__ == "__main__":
    main()
