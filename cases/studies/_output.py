"""Shared output helpers for studies: output folder, summary.json, figures, arrays."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def prepare_output(out_dir) -> Path:
    """Create ``out_dir`` (and parents) and return it as a Path."""
    path = Path(out_dir)
    path.mkdir(parents=True, exist_ok=True)
    return path


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if np.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value


def write_json(path, data: dict) -> Path:
    """Write ``data`` as indented JSON (numpy types converted, non-finite -> null)."""
    path = Path(path)
    path.write_text(json.dumps(_jsonable(data), indent=2) + "\n")
    return path


def write_parameters_if_converged(fit, out: Path, files: dict) -> None:
    """``out/aerofoil.json`` from ``fit.parameters`` (recorded in ``files``) only if ``fit.success``.

    A parameter file that every other command accepts is written only for a converged fit;
    after a failure one left from an earlier run is removed: it does not belong to this summary.
    """
    path = out / "aerofoil.json"
    if fit.success:
        files["aerofoil"] = fit.parameters.save_json(path)
    elif path.exists():
        path.unlink()


def save_figure(figure, path) -> Path:
    """Save a matplotlib figure as PNG at 150 dpi and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    figure.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(figure)
    return path


def use_headless_backend() -> None:
    """Select matplotlib's Agg backend (studies never open windows)."""
    import matplotlib

    matplotlib.use("Agg")
