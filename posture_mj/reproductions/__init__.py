"""Reproductions of the papers' simulations: ``posture-mj reproduce NAME [--quick] --out DIR``.

Each module here registers one reproduction with :func:`register`; a reproduction is a function
``run(out: Path, quick: bool) -> dict`` that writes PNG figures and ``results.json`` under
``out`` and returns the results (numbers compared with the paper's figures and tables).
Reproductions are imported lazily, so the core does not import them.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import unknown_name

Runner = Callable[[Path, bool], dict[str, Any]]

#: name -> module (imported when the reproduction is run)
MODULES: dict[str, str] = {
    "chow": "posture_mj.reproductions.chow",
    "hou": "posture_mj.reproductions.hou",
    "askarian": "posture_mj.reproductions.askarian",
}
_RUNNERS: dict[str, Runner] = {}


def register(name: str) -> Callable[[Runner], Runner]:
    """Decorator registering a reproduction runner under ``name``."""

    def deco(fn: Runner) -> Runner:
        _RUNNERS[name] = fn
        return fn

    return deco


def available() -> list[str]:
    return sorted(MODULES)


def run(name: str, out: str | Path, quick: bool = False) -> dict[str, Any]:
    """Run reproduction ``name``, writing its figures and ``results.json`` under ``out``."""
    if name not in MODULES:
        raise unknown_name("reproduction", name, MODULES)
    importlib.import_module(MODULES[name])
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = _RUNNERS[name](out, quick)
    write_results(out / "results.json", results)
    return results


def write_results(path: Path, results: dict[str, Any]) -> None:
    """Write ``results`` as JSON atomically (temporary file renamed into place)."""
    tmp = path.with_name(f".tmp-{path.name}")
    tmp.write_text(json.dumps(results, indent=2, default=float) + "\n")
    tmp.replace(path)
