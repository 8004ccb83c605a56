"""The shipped gait dataset, the MLP and SVR learned from it, their files, and the learned gait
as the biped's warm start through the generic runner (no GA)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sim.core.scenario import ScenarioError, load_scenario
from sim.kinds.biped import learned
from tools.runner import RunOptions, run_scenario

ROOT = Path(__file__).resolve().parents[3]
FLAT = ROOT / "scenarios" / "biped_flat.yaml"


def test_the_shipped_dataset_covers_the_terrain_conditions():
    data = learned.read_dataset()
    assert data.X.shape[1] == 4 and data.Y.shape[1] == 10 and len(data) >= 60
    slope, stairs, turn, length = data.X.T
    assert (slope < 0).any() and (slope > 0).any()
    assert (stairs < 0).any() and (stairs > 0).any()
    assert (turn < 0).any() and (turn > 0).any()
    assert np.ptp(length) >= 0.1
    assert np.all(data.Y[:, -1] > 0)  # W


@pytest.mark.slow
def test_models_learn_the_dataset_and_report_held_out_error():
    data = learned.read_dataset()
    svr = learned.held_out_errors(data, "svr")
    assert set(svr) == set(learned.TARGETS)
    # better than predicting the mean (MAE/std of 0.8 for a normal target) on every P
    assert all(svr[t]["mae_over_std"] < 0.6 for t in learned.TARGETS), svr
    model = learned.shipped("mlp")
    fit = model.predict(data.X)
    assert fit.shape == data.Y.shape
    assert np.mean(np.abs(fit - data.Y) / data.Y.std(axis=0)) < 0.6  # it learned something


@pytest.mark.slow
def test_a_saved_model_loads_back_and_other_files_are_refused(tmp_path):
    model = learned.shipped("svr")
    model.save(tmp_path / "m.skops")
    again = learned.load(tmp_path / "m.skops")
    x = learned.read_dataset().X[:5]
    np.testing.assert_array_equal(again.predict(x), model.predict(x))
    import skops.io as sio

    sio.dump({"name": "svr", "estimator": np.random.default_rng}, tmp_path / "bad.skops")
    with pytest.raises(ValueError, match="refusing"):
        learned.load(tmp_path / "bad.skops")


def test_a_warm_start_file_is_located_when_missing(tmp_path):
    (tmp_path / "s.yaml").write_text(FLAT.read_text())
    with pytest.raises(ScenarioError) as err:
        load_scenario(tmp_path / "s.yaml", ["gait.warm_start=none.skops"])
    (issue,) = err.value.issues
    assert issue.field == "gait.warm_start" and "no such file" in issue.message


@pytest.mark.slow
def test_the_warm_start_replaces_the_ga_and_reaches_the_cold_work(tmp_path):
    quick = ["verify.solutions=0"]
    cold = run_scenario(FLAT, RunOptions(out=tmp_path / "cold", overrides=quick, mcap=False))
    warm = run_scenario(
        FLAT,
        RunOptions(out=tmp_path / "warm", overrides=[*quick, "gait.warm_start=svr"], mcap=False),
    )
    stages = [s["stage"] for s in warm.result["solutions"]]
    assert stages == ["warm", "refined"]
    assert warm.result["timing"]["ga_evals"] == 1  # the one learned gait, no GA
    # the learned gait is generation 0 of the recording
    assert len(warm.result["solutions"][0]["P_vector"]) == 9

    def best(result):
        return min(s["objectives"]["work"] for s in result["solutions"] if s["feasible"])

    assert best(warm.result) == pytest.approx(best(cold.result), rel=0.01)
    facts = json.loads((tmp_path / "warm" / "result.json").read_text())["warm_start"]
    assert facts["model"] == "svr" and facts["descriptors"]["step_length"] == 0.16
    # the model went with the run, and a scenario can name it
    saved = tmp_path / "warm" / "gait_model.skops"
    (tmp_path / "again.yaml").write_text(FLAT.read_text())
    again = load_scenario(tmp_path / "again.yaml", ["gait.warm_start=warm/gait_model.skops"])
    assert again.warm_start_file == saved.resolve()
    from sim.kinds.biped.problem import BipedProblem

    np.testing.assert_allclose(BipedProblem(again).warm_start(), warm.kind.problem.warm_start())
