"""The gait dataset and the models learned from it (lecture 20: a database of energy-optimal
gaits over terrain conditions, learned by a neural net and a support vector machine).

Dataset: one row per optimised step (a `cosim sweep` of the biped, see `data/README.md`):
the terrain descriptors `FEATURES` (slope, stair height, turning angle, step length; zero where
a condition is absent) -> the optimal P1..P9 (`gait.PARAM_NAMES`) and the work W.

Models: scikit-learn, each a `Pipeline` with its inputs standardised, inside a
`TransformedTargetRegressor` that standardises the ten targets too (P's parts differ in
scale by 100x): an `MLPRegressor` ("mlp") and an `SVR` per target ("svr",
`MultiOutputRegressor`). Held-out error per target: k-fold cross-validation, seeded.

Persistence: skops (`skops.io`), not joblib/pickle: a model file can be named in a scenario
(`gait.warm_start: file.skops`), and loading a pickle runs whatever code it holds, while skops
loads only the types it is told to trust (`TRUSTED`); anything else is refused.
"""

from __future__ import annotations

import csv
import json
import math
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sim.kinds.biped.gait import PARAM_NAMES

FEATURES = ("slope", "stair_height", "turn", "step_length")
FEATURE_UNITS = ("rad", "m", "rad", "m")
TARGETS = (*PARAM_NAMES, "work")
ModelName = Literal["mlp", "svr"]
MODELS: tuple[ModelName, ...] = ("mlp", "svr")
#: the dataset shipped with the kind
DATASET = "gaits.csv"
#: types a saved model may hold besides scikit-learn's and numpy's own defaults
TRUSTED = [
    "sklearn.neural_network._stochastic_optimizers.AdamOptimizer",
]


@dataclass(frozen=True)
class Dataset:
    X: np.ndarray  # (n, 4) FEATURES
    Y: np.ndarray  # (n, 10) TARGETS
    source: str

    def __len__(self) -> int:
        return len(self.X)


def descriptors(config: Any) -> np.ndarray:
    """A biped config's terrain descriptors, in `FEATURES` order."""
    stairs = config.terrain.type == "stairs"
    return np.array(
        [config.slope, config.rise if stairs else 0.0, config.gait.turn, config.gait.step_length]
    )


# -- the dataset -----------------------------------------------------------------------------
def read_dataset(path: str | Path | None = None) -> Dataset:
    """The dataset CSV (default: the one shipped in `sim/kinds/biped/data/`)."""
    if path is None:
        ref = resources.files("sim.kinds.biped").joinpath("data", DATASET)
        text, source = ref.read_text(), f"sim/kinds/biped/data/{DATASET}"
    else:
        text, source = Path(path).read_text(), str(path)
    rows = list(csv.DictReader(text.splitlines()))
    X = np.array([[float(r[k]) for k in FEATURES] for r in rows], float).reshape(-1, len(FEATURES))
    Y = np.array([[float(r[k]) for k in TARGETS] for r in rows], float).reshape(-1, len(TARGETS))
    return Dataset(X=X, Y=Y, source=source)


def write_dataset(path: str | Path, rows: list[dict[str, Any]]) -> None:
    """Rows of FEATURES + TARGETS (+ any extra columns) as CSV, numbers with 6 significant
    digits (small to ship, well below the solver's accuracy)."""
    extra = [k for k in rows[0] if k not in FEATURES + TARGETS] if rows else []
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=[*FEATURES, *TARGETS, *extra])
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def dataset_rows(sweep_dirs: list[Path]) -> tuple[list[dict[str, Any]], list[str]]:
    """Rows from biped sweep folders (each point's resolved scenario.yaml and result.json):
    the best feasible solution of each completed point; and why the others were left out."""
    import yaml

    rows, left_out = [], []
    for sweep in sweep_dirs:
        for point in sorted(p for p in Path(sweep).iterdir() if p.is_dir()):
            result_file = point / "result.json"
            if point.name.endswith(".partial") or not result_file.is_file():
                left_out.append(f"{point}: not completed")
                continue
            result = json.loads(result_file.read_text())
            best = [s for s in result["solutions"] if s.get("feasible") and "P_vector" in s]
            if not best:
                left_out.append(f"{point}: no feasible step")
                continue
            sol = min(best, key=lambda s: s["objectives"]["work"])
            sc = yaml.safe_load((point / "scenario.yaml").read_text())
            t, g = sc["terrain"], sc["gait"]
            row: dict[str, Any] = {
                "slope": float(t.get("angle", 0.0)) if t["type"] == "slope" else 0.0,
                "stair_height": float(t["height"]) if t["type"] == "stairs" else 0.0,
                "turn": float(g["turn"]),
                "step_length": float(g["step_length"]),
            }
            row |= {n: float(v) for n, v in zip(PARAM_NAMES, sol["P_vector"], strict=True)}
            row["work"] = float(sol["objectives"]["work"])
            row["stage"] = sol["stage"]
            rows.append(row)
    rows.sort(key=lambda r: tuple(r[k] for k in FEATURES))
    return rows, left_out


# -- the models ------------------------------------------------------------------------------
def make_model(name: ModelName, seed: int = 0):
    """An untrained model: scaled inputs and targets around an MLP or one SVR per target."""
    from sklearn.compose import TransformedTargetRegressor
    from sklearn.multioutput import MultiOutputRegressor
    from sklearn.neural_network import MLPRegressor
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVR

    if name == "mlp":
        inner = MLPRegressor(
            hidden_layer_sizes=(16, 16),
            activation="tanh",
            solver="lbfgs",
            alpha=0.1,  # strong: the GA's optima are noisy, 73 rows
            max_iter=1000,
            random_state=seed,
        )
    elif name == "svr":
        inner = MultiOutputRegressor(SVR(kernel="rbf", C=10.0, epsilon=0.02, gamma="scale"))
    else:
        raise ValueError(f"unknown model {name!r}: use one of {MODELS}")
    pipe = Pipeline([("scale", StandardScaler()), (name, inner)])
    return TransformedTargetRegressor(regressor=pipe, transformer=StandardScaler())


@contextmanager
def _quiet():
    """lbfgs stopping at max_iter is the budget we chose, not a fault."""
    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        yield


def dataset_range(data: Dataset) -> np.ndarray:
    """Box of the descriptors the dataset covers, one per ground class: (2, 2, 4) as
    [class][lo, hi][FEATURES], class 0 the ground rows (no stair), 1 the stair rows. One box
    over all rows would call a 0.27 m step on flat ground covered because the stair rows go
    to 0.29 m, while the flat and turning rows end at 0.22 m."""
    out = np.zeros((2, 2, len(FEATURES)))
    stairs = data.X[:, 1] != 0.0
    for c, rows in enumerate((~stairs, stairs)):
        X = data.X[rows] if rows.any() else data.X
        out[c] = X.min(axis=0), X.max(axis=0)
    return out


@dataclass
class GaitModel:
    """A trained model: terrain descriptors -> P1..P9 and W; `span` the dataset's
    `dataset_range` (None for a model file saved without it: then nothing is clamped)."""

    name: ModelName
    estimator: Any
    source: str = ""
    span: np.ndarray | None = None

    def clamp(self, X: np.ndarray) -> np.ndarray:
        """Descriptors (n, 4) moved into the dataset's box of their ground class: the model
        is asked only where it was trained (outside it an RBF SVR falls back towards the mean
        gait); the refinement then solves the step as it is."""
        X = np.atleast_2d(np.asarray(X, float))
        if self.span is None:
            return X.copy()
        box = self.span[(X[:, 1] != 0.0).astype(int)]
        return np.clip(X, box[:, 0], box[:, 1])

    def predict(self, X: np.ndarray) -> np.ndarray:
        """(n, 10) TARGETS for descriptors (n, 4)."""
        return np.asarray(self.estimator.predict(np.atleast_2d(np.asarray(X, float))), float)

    def gait(self, X: np.ndarray) -> np.ndarray:
        """P (n, 9) for descriptors (n, 4)."""
        return self.predict(X)[:, : len(PARAM_NAMES)]

    def save(self, path: str | Path) -> None:
        import skops.io as sio

        obj = {"name": self.name, "estimator": self.estimator, "source": self.source}
        if self.span is not None:
            obj["span"] = self.span
        sio.dump(obj, path)


def train(data: Dataset, name: ModelName, seed: int = 0) -> GaitModel:
    """A model fitted to the whole dataset (deterministic for one seed)."""
    with _quiet():
        est = make_model(name, seed).fit(data.X, data.Y)
    return GaitModel(name=name, estimator=est, source=data.source, span=dataset_range(data))


def load(path: str | Path) -> GaitModel:
    """A model saved by `GaitModel.save`; files holding other than scikit-learn's, numpy's and
    `TRUSTED` types are refused (ValueError naming them)."""
    import skops.io as sio

    untrusted = sio.get_untrusted_types(file=path)
    unknown = sorted(set(untrusted) - set(TRUSTED))
    if unknown:
        raise ValueError(f"{path}: refusing to load types {unknown}")
    obj = sio.load(path, trusted=untrusted)
    if not isinstance(obj, dict) or obj.get("name") not in MODELS:
        raise ValueError(f"{path}: not a gait model saved by cosim")
    span = obj.get("span")
    return GaitModel(
        name=obj["name"],
        estimator=obj["estimator"],
        source=str(obj.get("source")),
        span=None if span is None else np.asarray(span, float),
    )


@cache
def load_cached(path: str) -> GaitModel:
    """`load`, once per process and file."""
    return load(path)


@cache
def shipped(name: ModelName) -> GaitModel:
    """The model of that name trained on the shipped dataset (once per process)."""
    return train(read_dataset(), name)


def held_out_errors(
    data: Dataset, name: ModelName, folds: int = 5, seed: int = 0
) -> dict[str, dict[str, float]]:
    """k-fold cross-validated error of each target: mean absolute error, RMS error and the
    MAE as a share of the target's spread in the dataset (its standard deviation)."""
    from sklearn.model_selection import KFold, cross_val_predict

    kf = KFold(n_splits=min(folds, len(data)), shuffle=True, random_state=seed)
    with _quiet():
        pred = cross_val_predict(make_model(name, seed), data.X, data.Y, cv=kf)
    err = pred - data.Y
    spread = data.Y.std(axis=0)
    out = {}
    for j, t in enumerate(TARGETS):
        mae = float(np.mean(np.abs(err[:, j])))
        out[t] = {
            "mae": mae,
            "rmse": float(math.sqrt(np.mean(err[:, j] ** 2))),
            "mae_over_std": mae / float(spread[j]) if spread[j] > 0 else 0.0,
        }
    return out


def error_table(data: Dataset, folds: int = 5, seed: int = 0) -> list[dict[str, Any]]:
    """Held-out MAE per target for every model: rows of target, unit, spread, mlp, svr."""
    from sim.kinds.biped.gait import PARAM_UNITS

    errs = {m: held_out_errors(data, m, folds, seed) for m in MODELS}
    units = (*PARAM_UNITS, "J")
    rows = []
    for j, t in enumerate(TARGETS):
        row: dict[str, Any] = {"target": t, "unit": units[j], "std": float(data.Y[:, j].std())}
        for m in MODELS:
            row[f"{m}_mae"] = errs[m][t]["mae"]
            row[f"{m}_mae_over_std"] = errs[m][t]["mae_over_std"]
        rows.append(row)
    return rows
