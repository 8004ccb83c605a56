"""Mutation testing of cosim's core modules with mutmut, one module at a time.

    python -m tools.mutation                        # every module of [tool.cosim.mutation]
    python -m tools.mutation optim/ga.py sim/scenario.py
    python -m tools.mutation --list                 # modules and their test files
    python -m tools.mutation optim/ga.py --survivors   # also show each survivor's diff

Why a script around `mutmut run`: mutmut 3 reads its configuration only from pyproject.toml
in the working directory and cannot be told a module on the command line. So each module runs
in its own scratch copy of the project (`.mutation/<module>/`, git-ignored) whose
pyproject.toml narrows `[tool.mutmut]` to that module (`only_mutate`) and to the fast test
files listed for it in `[tool.cosim.mutation]` (`pytest_add_cli_args_test_selection`); mutmut
then runs, per mutant, only those tests that reach the mutated function. Results stay in the
scratch copy (`cd .mutation/<module> && mutmut show NAME` or `mutmut browse`); a second run of
an unchanged module reuses them.

Prints one line per module, `killed/total` and the score, then the surviving mutant names;
exits 1 when a module scores below `--min-score` (default 0.8), 2 on bad arguments.
Survivors that no test can kill (the mutant behaves as the original) are listed with the reason
in `[tool.cosim.mutation-equivalent]` (mutant name = "why"); they are printed as equivalent and
left out of the score (killed / (total - equivalent)).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRATCH = ROOT / ".mutation"
COPIED = ("sim", "optim", "bridge", "tools", "tests", "scenarios")
# mutmut's exit codes per mutant (mutmut/stats.py): what counts as killed
KILLED = {1, 3, -9, -11, 24, -24, 152, 255, 36, 37}
SURVIVED = {0}


def modules_table(pyproject: dict) -> dict[str, list[str]]:
    return pyproject["tool"]["cosim"]["mutation"]


def scratch_for(module: str) -> Path:
    return SCRATCH / module.replace("/", "__").removesuffix(".py")


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    return "[" + ", ".join(_toml_value(v) for v in value) + "]"


def prepare(module: str, tests: list[str], base: dict) -> Path:
    """A scratch copy of the project whose [tool.mutmut] mutates `module` against `tests`."""
    where = scratch_for(module)
    where.mkdir(parents=True, exist_ok=True)
    for name in COPIED:
        target = where / name
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(ROOT / name, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    config = dict(base)
    config["only_mutate"] = [module]
    config["pytest_add_cli_args_test_selection"] = list(tests)
    lines = ["[tool.mutmut]"] + [f"{k} = {_toml_value(v)}" for k, v in config.items()]
    lines += ["", "[tool.pytest.ini_options]"] + [
        f"{k} = {_toml_value(v)}" for k, v in _pytest_options().items()
    ]
    (where / "pyproject.toml").write_text("\n".join(lines) + "\n")
    return where


def _pytest_options() -> dict:
    """The project's pytest options without xdist's `-n`/`--dist`: mutmut runs its tests in
    one process, and without a pytest section of its own the scratch copy (inside the
    project) would take the project's, workers and all, and mutmut would find no test."""
    options = dict(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"])
    options = options["ini_options"]
    words = options.get("addopts", "").split()
    kept, skip = [], False
    for word in words:
        if skip:
            skip = False
        elif word in ("-n", "--dist", "--numprocesses"):
            skip = True
        elif not word.startswith(("-n=", "--dist=", "--numprocesses=")):
            kept.append(word)
    return {k: v for k, v in options.items() if k != "addopts"} | {"addopts": " ".join(kept)}


def results(where: Path, module: str) -> dict[str, int | None]:
    """mutant name -> mutmut's exit code (None: not run)."""
    meta = where / "mutants" / (module + ".meta")
    if not meta.exists():
        return {}
    return json.loads(meta.read_text())["exit_code_by_key"]


def equivalents_table(pyproject: dict) -> dict[str, str]:
    return pyproject["tool"]["cosim"].get("mutation-equivalent", {})


def run_module(
    module: str,
    tests: list[str],
    base: dict,
    jobs: int,
    show: bool,
    equivalent: dict[str, str] | None = None,
) -> float:
    where = prepare(module, tests, base)
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    cmd = [sys.executable, "-m", "mutmut", "run", "--max-children", str(jobs)]
    done = subprocess.run(cmd, cwd=where, env=env, capture_output=True, text=True)
    codes = results(where, module)
    if done.returncode != 0 or not codes:
        sys.stderr.write(done.stdout[-4000:] + done.stderr[-4000:])
        raise SystemExit(f"error: mutmut failed on {module} (exit {done.returncode})")
    equivalent = equivalent or {}
    killed = [k for k, c in codes.items() if c in KILLED]
    same = sorted(k for k, c in codes.items() if c in SURVIVED and k in equivalent)
    survived = sorted(k for k, c in codes.items() if c in SURVIVED and k not in equivalent)
    other = sorted(f"{k} (exit {c})" for k, c in codes.items() if c not in KILLED | SURVIVED)
    counted = len(codes) - len(same)
    score = len(killed) / counted if counted else 1.0
    print(
        f"{module}: {len(killed)}/{counted} killed ({100 * score:.1f} %)"
        + (f", {len(same)} equivalent left out" if same else ""),
        flush=True,
    )
    for name in same:
        print(f"  equivalent: {name}: {equivalent[name]}")
    for name in survived:
        print(f"  survived: {name}")
        if show:
            diff = subprocess.run(
                [sys.executable, "-m", "mutmut", "show", name],
                cwd=where,
                capture_output=True,
                text=True,
            ).stdout
            changed = [
                line
                for line in diff.splitlines()
                if line[:1] in "+-" and not line.startswith(("+++", "---"))
            ]
            print("    " + "\n    ".join(changed))
    for name in other:
        print(f"  not killed: {name}")
    return score


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", help="e.g. optim/ga.py (default: all)")
    parser.add_argument("--list", action="store_true", help="list modules and their tests")
    parser.add_argument("--jobs", type=int, default=1, help="mutants tested at once (1)")
    parser.add_argument("--min-score", type=float, default=0.8)
    parser.add_argument("--survivors", action="store_true", help="show survivors' diffs")
    args = parser.parse_args(argv)
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    table = modules_table(pyproject)
    if args.list:
        for module, tests in table.items():
            print(f"{module}: {' '.join(tests)}")
        return 0
    unknown = [m for m in args.modules if m not in table]
    if unknown:
        print(f"error: not a mutation-tested module: {', '.join(unknown)}", file=sys.stderr)
        print(f"known: {', '.join(table)}", file=sys.stderr)
        return 2
    base = {k: v for k, v in pyproject["tool"]["mutmut"].items() if k != "only_mutate"}
    low = []
    for module in args.modules or list(table):
        score = run_module(
            module, table[module], base, args.jobs, args.survivors, equivalents_table(pyproject)
        )
        if score < args.min_score:
            low.append(module)
    if low:
        print(f"below {args.min_score:.0%}: {', '.join(low)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
