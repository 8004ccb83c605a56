"""The biped's gait dataset and its learned models, from the command line.

    python -m tools.gait_model dataset SWEEP_DIR... --out sim/kinds/biped/data/gaits.csv
    python -m tools.gait_model report [--dataset FILE] [--json FILE]   # held-out error table
    python -m tools.gait_model save mlp --out gait_model.skops        # a model file

`dataset` reads biped sweep folders (`cosim sweep`, see sim/kinds/biped/data/README.md);
`report` prints the k-fold held-out error of each of P1..P9 and W for the MLP and the SVR.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console
from rich.table import Table

from sim.kinds.biped import learned


def _dataset(args: argparse.Namespace) -> None:
    rows, left_out = learned.dataset_rows([Path(d) for d in args.sweeps])
    learned.write_dataset(args.out, rows)
    print(f"{len(rows)} rows to {args.out}; {len(left_out)} points left out")
    for why in left_out:
        print(f"  {why}")


def _report(args: argparse.Namespace) -> None:
    data = learned.read_dataset(args.dataset)
    rows = learned.error_table(data, folds=args.folds, seed=args.seed)
    table = Table(
        "target",
        "unit",
        "std",
        "MLP MAE",
        "MLP MAE/std",
        "SVR MAE",
        "SVR MAE/std",
        title=f"held-out error, {args.folds}-fold, {len(data)} rows of {data.source}",
    )
    for r in rows:
        table.add_row(
            r["target"],
            r["unit"],
            f"{r['std']:.4g}",
            f"{r['mlp_mae']:.4g}",
            f"{r['mlp_mae_over_std']:.2f}",
            f"{r['svr_mae']:.4g}",
            f"{r['svr_mae_over_std']:.2f}",
        )
    Console().print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")


def _save(args: argparse.Namespace) -> None:
    model = learned.train(learned.read_dataset(args.dataset), args.model)
    model.save(args.out)
    print(f"{args.model} trained on {model.source} saved to {args.out}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m tools.gait_model")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("dataset", help="sweep folders -> dataset CSV")
    p.add_argument("sweeps", nargs="+")
    p.add_argument("--out", required=True)
    p.set_defaults(run=_dataset)
    p = sub.add_parser("report", help="held-out error per target")
    p.add_argument("--dataset", default=None)
    p.add_argument("--folds", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None)
    p.set_defaults(run=_report)
    p = sub.add_parser("save", help="train a model and save it (skops)")
    p.add_argument("model", choices=learned.MODELS)
    p.add_argument("--dataset", default=None)
    p.add_argument("--out", required=True)
    p.set_defaults(run=_save)
    args = parser.parse_args(argv)
    args.run(args)


if __name__ == "__main__":
    main()
