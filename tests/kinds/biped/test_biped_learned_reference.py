"""The learned gait models against independent references: terrain descriptors of hand-worked
configs and sweep folders, a synthetic dataset of a known smooth function (held-out error
bounded), invariance to the units of features and targets (they are standardised), and a
stair config's prediction using its stair height."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

# learned imports these lazily: imported here once, not again by every forked mutant run
import sklearn.compose
import sklearn.model_selection
import sklearn.multioutput
import sklearn.neural_network
import sklearn.pipeline
import sklearn.preprocessing
import sklearn.svm  # noqa: F401
import skops.io  # noqa: F401
import yaml

from sim.core.scenario import load_scenario, parse_scenario
from sim.kinds.biped import learned
from sim.kinds.biped.gait import PARAM_NAMES
from sim.kinds.biped.problem import BipedProblem


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """lbfgs on tiny matrices: BLAS threads only contend (10x slower on a busy machine)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        yield


def _cfg(text: str = ""):
    return parse_scenario(f"name: t\nkind: biped\n{text}")


def test_descriptors_of_hand_worked_configs() -> None:
    """(slope, stair height, turn, step length): each only where its terrain has it."""
    stairs = _cfg("terrain: {type: stairs, height: 0.05}\ngait: {step_length: 0.2}\n")
    np.testing.assert_allclose(learned.descriptors(stairs), [0.0, 0.05, 0.0, 0.2])
    down = _cfg("terrain: {type: stairs, height: -0.03}\ngait: {step_length: 0.22}\n")
    np.testing.assert_allclose(learned.descriptors(down), [0.0, -0.03, 0.0, 0.22])
    slope = _cfg("terrain: {type: slope, angle: -0.12}\ngait: {step_length: 0.14}\n")
    # a slope rises L tan(angle) a step, but that is no stair height
    np.testing.assert_allclose(learned.descriptors(slope), [-0.12, 0.0, 0.0, 0.14])
    turn = _cfg("gait: {turn: -0.25, step_length: 0.18}\n")
    np.testing.assert_allclose(learned.descriptors(turn), [0.0, 0.0, -0.25, 0.18])
    np.testing.assert_allclose(learned.descriptors(_cfg()), [0.0, 0.0, 0.0, 0.16])


def _point(folder: Path, terrain: dict, gait: dict, solutions: list[dict] | None) -> None:
    folder.mkdir(parents=True)
    sc = {"name": "t", "kind": "biped", "terrain": terrain, "gait": gait}
    (folder / "scenario.yaml").write_text(yaml.safe_dump(sc))
    if solutions is not None:
        (folder / "result.json").write_text(json.dumps({"solutions": solutions}))


def _sol(work: float, feasible: bool = True, stage: str = "refined", p0: float = 0.2) -> dict:
    return {
        "feasible": feasible,
        "P_vector": [p0, *range(1, 9)],
        "objectives": {"work": work},
        "stage": stage,
    }


def test_dataset_rows_take_each_points_terrain_and_best_feasible_step(tmp_path) -> None:
    """Sweep folders -> rows: stair height from stairs, slope from slopes, turn and length
    from the gait; the least work of the feasible solutions; others left out with why."""
    sweep = tmp_path / "sweep"
    _point(
        sweep / "a", {"type": "stairs", "height": 0.04}, {"turn": 0.0, "step_length": 0.2},
        [_sol(9.0, p0=0.3), _sol(7.0, p0=0.4, stage="ga"), _sol(5.0, feasible=False)],
    )  # fmt: skip
    _point(
        sweep / "b", {"type": "slope", "angle": -0.1}, {"turn": 0.0, "step_length": 0.15},
        [_sol(6.0, p0=0.25)],
    )  # fmt: skip
    _point(  # an angle on flat ground is no slope
        sweep / "c", {"type": "flat", "angle": 0.3}, {"turn": 0.2, "step_length": 0.16},
        [_sol(4.0, p0=0.35)],
    )  # fmt: skip
    _point(sweep / "g", {"type": "slope"}, {"turn": 0.0, "step_length": 0.3}, [_sol(2.0)])
    _point(sweep / "d", {"type": "flat"}, {"turn": 0.0, "step_length": 0.16}, [_sol(1.0, False)])
    _point(sweep / "e.partial", {"type": "flat"}, {"turn": 0.0, "step_length": 0.1}, [_sol(1.0)])
    _point(sweep / "f", {"type": "flat"}, {"turn": 0.0, "step_length": 0.1}, None)
    (sweep / "notes.txt").write_text("not a point")
    rows, left_out = learned.dataset_rows([sweep])
    feats = [tuple(r[k] for k in learned.FEATURES) for r in rows]
    # sorted by the features: slope first
    assert feats == [
        (-0.1, 0.0, 0.0, 0.15),
        (0.0, 0.0, 0.0, 0.3),  # a slope without its angle: level
        (0.0, 0.0, 0.2, 0.16),
        (0.0, 0.04, 0.0, 0.2),
    ]
    stairs = rows[3]
    assert stairs["dsp"] == 0.4 and stairs["work"] == 7.0 and stairs["stage"] == "ga"
    assert [stairs[n] for n in PARAM_NAMES[1:]] == [float(k) for k in range(1, 9)]
    assert rows[0]["dsp"] == 0.25 and rows[1]["work"] == 2.0 and rows[2]["work"] == 4.0
    assert sorted(left_out) == [
        f"{sweep / 'd'}: no feasible step",
        f"{sweep / 'e.partial'}: not completed",
        f"{sweep / 'f'}: not completed",
    ]


def test_dataset_file_round_trip_with_six_digits(tmp_path) -> None:
    """write_dataset keeps 6 significant digits and extra columns; read_dataset reads back."""
    rows = [
        {
            **dict.fromkeys(learned.FEATURES, 0.0),
            **{t: 1.0 + k for k, t in enumerate(learned.TARGETS)},
        }
        for _ in range(2)
    ]
    rows[0] |= {"stair_height": 0.0123456789, "work": 12.3456789, "stage": "refined"}
    rows[1] |= {"slope": -0.1}  # the first row's columns make the header
    path = tmp_path / "g.csv"
    learned.write_dataset(path, rows)
    header, first = path.read_text().splitlines()[:2]
    assert header.split(",") == [*learned.FEATURES, *learned.TARGETS, "stage"]
    assert "0.0123457" in first and "12.3457" in first and first.endswith("refined")
    assert path.read_text().splitlines()[2].endswith(",")  # no stage in the second row
    data = learned.read_dataset(path)
    assert data.X.shape == (2, 4) and data.Y.shape == (2, 10) and len(data) == 2
    np.testing.assert_allclose(data.X[:, 1], [0.0123457, 0.0])
    np.testing.assert_allclose(data.X[:, 0], [0.0, -0.1])
    np.testing.assert_allclose(data.Y[0], [*range(1, 10), 12.3457])
    assert data.source == str(path)
    learned.write_dataset(tmp_path / "empty.csv", [])
    empty = learned.read_dataset(tmp_path / "empty.csv")
    assert empty.X.shape == (0, 4) and empty.Y.shape == (0, 10)
    assert learned.read_dataset().source == "sim/kinds/biped/data/gaits.csv"


def test_the_shipped_dataset_has_each_condition_alone() -> None:
    """A stair height only with no slope and no turn (terrain types exclude each other)."""
    X = learned.read_dataset().X
    stairs = X[:, 1] != 0
    assert stairs.sum() >= 6
    assert np.all(X[stairs, 0] == 0) and np.all(X[stairs, 2] == 0)
    assert np.all(X[X[:, 0] != 0, 2] == 0)


# -- synthetic data --------------------------------------------------------------------------
SCALES = np.array([1.0, 0.05, 1.0, 0.1, 0.1, 0.01, 0.02, 0.1, 0.01, 20.0])


def _truth(X: np.ndarray) -> np.ndarray:
    """A smooth known function of the four features, ten targets 2000x apart in scale."""
    u = (X - [0.0, 0.0, 0.0, 0.17]) / [0.2, 0.05, 0.3, 0.07]  # about [-1, 1]
    cols = [
        np.sin(1.2 * u[:, 0] + 0.5 * u[:, 3]),
        u[:, 1] + 0.3 * u[:, 1] ** 2,
        np.cos(u[:, 2]) - 0.4 * u[:, 3],
        0.5 * u[:, 0] * u[:, 3],
        np.tanh(u[:, 1] - u[:, 2]),
        u[:, 2],
        0.6 * u[:, 3] + 0.2 * np.sin(2 * u[:, 1]),
        np.exp(-0.5 * u[:, 0] ** 2),
        u[:, 1] * u[:, 2],
        2.0 + u[:, 3] + 0.5 * u[:, 0] ** 2,
    ]
    return np.column_stack(cols) * SCALES


def _synthetic(n: int, seed: int) -> learned.Dataset:
    rng = np.random.default_rng(seed)
    X = np.column_stack(
        [
            rng.uniform(-0.2, 0.2, n),
            rng.uniform(-0.05, 0.05, n),
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(0.1, 0.24, n),
        ]
    )
    return learned.Dataset(X=X, Y=_truth(X), source="synthetic")


@pytest.fixture(scope="module")
def synthetic():
    return _synthetic(160, 1)


def test_a_known_smooth_function_is_learned_within_a_held_out_bound(synthetic):
    """SVR: k-fold held-out MAE under a share of each target's spread, and on fresh points."""
    name, bound = "svr", 0.12
    errs = learned.held_out_errors(synthetic, name, folds=4)
    assert set(errs) == set(learned.TARGETS)
    for t, e in errs.items():
        assert e["mae_over_std"] < bound, (t, e)
        assert e["mae"] <= e["rmse"] + 1e-15
    j = learned.TARGETS.index("work")
    assert errs["work"]["mae"] == pytest.approx(
        errs["work"]["mae_over_std"] * synthetic.Y[:, j].std()
    )
    model = learned.train(synthetic, name)
    assert model.name == name and model.source == "synthetic"
    fresh = _synthetic(60, 2)
    pred = model.predict(fresh.X)
    assert pred.shape == (60, 10)
    share = np.abs(pred - fresh.Y).mean(axis=0) / fresh.Y.std(axis=0)
    assert np.all(share < bound), share
    np.testing.assert_array_equal(model.gait(fresh.X), pred[:, :9])
    np.testing.assert_allclose(model.predict(fresh.X[0]), pred[:1], rtol=1e-12)


def test_the_mlp_learns_a_known_smooth_function() -> None:
    """MLP trained on 80 rows: error on fresh points under a share of each target's spread."""
    model = learned.train(_synthetic(80, 1), "mlp")
    fresh = _synthetic(60, 2)
    share = np.abs(model.predict(fresh.X) - fresh.Y).mean(axis=0) / fresh.Y.std(axis=0)
    assert np.all(share < 0.2), share


def test_held_out_error_by_hand_on_a_constant_and_a_linear_target() -> None:
    """A constant target: zero error and share 0 (no spread); folds capped by the rows."""
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (6, 4))
    Y = np.column_stack([np.full(6, 0.3), X @ [1.0, 2.0, -1.0, 0.5], np.zeros((6, 8))])
    errs = learned.held_out_errors(learned.Dataset(X, Y, "t"), "svr", folds=10)
    assert errs["dsp"] == {
        "mae": pytest.approx(0.0),
        "rmse": pytest.approx(0.0),
        "mae_over_std": 0.0,
    }
    assert errs["hip_x0"]["mae"] > 0 and errs["hip_x0"]["mae_over_std"] > 0


def test_held_out_folds_are_shuffled_by_the_seed(synthetic) -> None:
    """The same seed, the same folds and errors; another seed, other folds."""
    small = learned.Dataset(synthetic.X[:30], synthetic.Y[:30], "s")
    a = learned.held_out_errors(small, "svr", folds=3, seed=1)
    assert a == learned.held_out_errors(small, "svr", folds=3, seed=1)
    b = learned.held_out_errors(small, "svr", folds=3, seed=2)
    assert a["work"]["mae"] != b["work"]["mae"]
    # sorted rows in unshuffled folds would extrapolate (large errors); shuffled they do not
    order = np.argsort(small.X[:, 3])
    c = learned.held_out_errors(learned.Dataset(small.X[order], small.Y[order], "s"), "svr", 3, 1)
    assert c["work"]["mae"] < 2 * a["work"]["mae"]


def test_features_and_targets_are_standardised(synthetic) -> None:
    """Features in other units (mm of stair) and targets 1000x larger: the same model, its
    predictions scaled by the target's factor (scaled inputs and outputs, not raw)."""
    base = learned.train(synthetic, "svr")
    k = np.ones(4)
    k[1] = 1000.0  # stair height in mm
    m = np.ones(10)
    m[0], m[5] = 1000.0, 1e-3
    other = learned.train(learned.Dataset(synthetic.X * k, synthetic.Y * m, "s"), "svr")
    fresh = _synthetic(20, 5).X
    # equal to the solver's tolerance (raw units would change the fit by far more)
    diff = (other.predict(fresh * k) / m - base.predict(fresh)) / synthetic.Y.std(axis=0)
    assert np.abs(diff).max() < 1e-3
    est = base.estimator
    scaler = est.regressor_.named_steps["scale"]
    np.testing.assert_allclose(scaler.mean_, synthetic.X.mean(axis=0))
    np.testing.assert_allclose(scaler.scale_, synthetic.X.std(axis=0))
    np.testing.assert_allclose(est.transformer_.mean_, synthetic.Y.mean(axis=0))


def test_the_models_are_the_documented_ones() -> None:
    """mlp: 16x16 tanh lbfgs, alpha 0.1, seeded; svr: RBF, C 10, epsilon 0.02; unknown names."""
    mlp = learned.make_model("mlp", seed=4).regressor.named_steps["mlp"]
    p = mlp.get_params()
    assert p["hidden_layer_sizes"] == (16, 16) and p["activation"] == "tanh"
    assert p["solver"] == "lbfgs" and p["alpha"] == 0.1 and p["max_iter"] == 1000
    assert p["random_state"] == 4
    svr = learned.make_model("svr").regressor.named_steps["svr"].estimator.get_params()
    assert svr["kernel"] == "rbf" and svr["C"] == 10.0 and svr["epsilon"] == 0.02
    assert svr["gamma"] == "scale"
    with pytest.raises(ValueError, match="unknown model 'knn'"):
        learned.make_model("knn")  # type: ignore[arg-type]
    d = _synthetic(40, 6)
    a, b = learned.train(d, "mlp", seed=1), learned.train(d, "mlp", seed=1)
    np.testing.assert_array_equal(a.predict(d.X), b.predict(d.X))
    assert not np.array_equal(learned.train(d, "mlp", seed=2).predict(d.X), a.predict(d.X))


def test_a_stair_configs_warm_start_uses_its_stair_height(tmp_path) -> None:
    """A model whose P1 is 0.3 + 4 x stair height: a stairs scenario's warm start is its
    prediction at the scenario's stair height (not 0), a slope's at its slope."""
    rng = np.random.default_rng(8)
    n = 80
    X = np.zeros((n, 4))
    X[:40, 1] = rng.uniform(-0.06, 0.06, 40)
    X[40:, 0] = rng.uniform(-0.2, 0.2, 40)
    X[:, 3] = rng.uniform(0.15, 0.25, n)
    Y = np.tile(np.linspace(0.2, 1.0, 10), (n, 1))
    Y[:, 0] = 0.3 + 4 * X[:, 1] - 0.5 * X[:, 0]
    model = learned.train(learned.Dataset(X, Y, "stairs"), "svr")
    model.save(tmp_path / "m.skops")
    for terrain, want in (
        ("{type: stairs, height: 0.05}", 0.3 + 4 * 0.05),
        ("{type: stairs, height: -0.04}", 0.3 - 4 * 0.04),
        ("{type: slope, angle: 0.15}", 0.3 - 0.5 * 0.15),
    ):
        (tmp_path / "s.yaml").write_text(
            f"name: t\nkind: biped\nterrain: {terrain}\n"
            "gait: {step_length: 0.2, warm_start: m.skops}\n"
        )
        cfg = load_scenario(tmp_path / "s.yaml")
        P = BipedProblem(cfg).warm_start()
        assert P.shape == (1, 9)
        assert P[0, 0] == pytest.approx(want, abs=0.02), terrain
        np.testing.assert_allclose(P, model.gait(learned.descriptors(cfg)[None]), rtol=1e-6)


def test_loading_refuses_what_is_not_a_gait_model(tmp_path) -> None:
    """A dict without a known model name, or not a dict: ValueError; load_cached is one load."""
    import skops.io as sio

    sio.dump({"name": "forest", "estimator": 1}, tmp_path / "a.skops")
    with pytest.raises(ValueError, match="not a gait model saved by cosim"):
        learned.load(tmp_path / "a.skops")
    sio.dump([1, 2], tmp_path / "b.skops")
    with pytest.raises(ValueError, match="not a gait model"):
        learned.load(tmp_path / "b.skops")
    model = learned.train(_synthetic(30, 9), "svr")
    model.save(tmp_path / "c.skops")
    again = learned.load_cached(str(tmp_path / "c.skops"))
    assert again is learned.load_cached(str(tmp_path / "c.skops"))
    assert again.name == "svr" and again.source == "synthetic"
    assert learned.shipped("svr") is learned.shipped("svr")
    assert learned.shipped("svr").source == "sim/kinds/biped/data/gaits.csv"


def test_error_table_rows_by_target(synthetic) -> None:
    """One row per target with its unit, spread and both models' held-out MAE."""
    small = learned.Dataset(synthetic.X[:24], synthetic.Y[:24], "s")
    rows = learned.error_table(small, folds=2)
    assert [r["target"] for r in rows] == list(learned.TARGETS)
    assert rows[0]["unit"] == "1" and rows[1]["unit"] == "m" and rows[-1]["unit"] == "J"
    svr = learned.held_out_errors(small, "svr", 2)
    mlp = learned.held_out_errors(small, "mlp", 2)
    for j, r in enumerate(rows):
        assert r["std"] == pytest.approx(small.Y[:, j].std())
        assert r["svr_mae"] == pytest.approx(svr[r["target"]]["mae"])
        assert r["mlp_mae"] == pytest.approx(mlp[r["target"]]["mae"])
        assert r["svr_mae_over_std"] == pytest.approx(svr[r["target"]]["mae_over_std"])
        assert r["mlp_mae_over_std"] == pytest.approx(mlp[r["target"]]["mae_over_std"])
    assert math.isfinite(rows[-1]["mlp_mae"])


def test_a_solution_with_the_wrong_number_of_parameters_is_refused(tmp_path) -> None:
    """P_vector must have the 9 parameters: a shorter one is an error, not a short row."""
    bad = _sol(3.0)
    bad["P_vector"] = bad["P_vector"][:8]
    _point(tmp_path / "s" / "a", {"type": "flat"}, {"turn": 0.0, "step_length": 0.16}, [bad])
    with pytest.raises(ValueError, match="zip"):
        learned.dataset_rows([tmp_path / "s"])


def test_held_out_defaults_folds_and_small_spreads() -> None:
    """Defaults: 5 folds, seed 0; the fold count matters; a target spread under 1 still
    divides its MAE."""
    d = _synthetic(24, 11)
    Y = d.Y.copy()
    Y[:, 0] *= 0.01  # a spread well under 1
    d = learned.Dataset(d.X, Y, "s")
    base = learned.held_out_errors(d, "svr")
    assert base == learned.held_out_errors(d, "svr", folds=5, seed=0)
    assert base != learned.held_out_errors(d, "svr", folds=3, seed=0)
    assert base["dsp"]["mae_over_std"] == pytest.approx(base["dsp"]["mae"] / Y[:, 0].std())
    assert learned.make_model("mlp").regressor.named_steps["mlp"].random_state == 0
    small = learned.Dataset(d.X[:12], d.Y[:12], "s")
    np.testing.assert_array_equal(
        learned.train(small, "mlp").predict(small.X),
        learned.train(small, "mlp", seed=0).predict(small.X),
    )
