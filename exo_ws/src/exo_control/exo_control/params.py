"""exo_control's parameter file (config/exo_control.yaml), read by the library and the node."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from exo_model.params import load as _load


def config_path(name: str = "exo_control.yaml") -> Path:
    return Path(str(resources.files("exo_control") / "config" / name))


def load(path: str | Path | None = None) -> dict:
    return dict(_load(str(path or config_path())))
