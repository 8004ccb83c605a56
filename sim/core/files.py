"""Files a scenario names: relative to the scenario's folder, and within it.

`sim.core.scenario.load_scenario` passes the folder in the validation context as
`scenario_dir`; text parsed without a folder (remote input over Zenoh) has none, and then a
scenario may not name files at all: a remote request must not read the server's disk.
"""

from __future__ import annotations

from pathlib import Path

from sim.core.config import FieldValueError


def scenario_file(name: str, folder: str | Path | None, field: str) -> Path:
    """The existing file `name` relative to `folder`, or a FieldValueError on `field`."""
    if folder is None:
        raise FieldValueError(field, "files need a scenario file on disk (no folder here)")
    rel = Path(name)
    if rel.is_absolute():
        raise FieldValueError(field, "must be relative to the scenario's folder")
    base = Path(folder).resolve()
    path = (base / rel).resolve()
    if not path.is_relative_to(base):
        raise FieldValueError(field, "must lie in the scenario's folder or below it")
    if not path.is_file():
        raise FieldValueError(field, f"no such file: {name} (relative to the scenario)")
    return path
