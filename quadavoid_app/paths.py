"""Where quadavoid finds the files it ships and keeps the user's own.

Shipped with the package, read-only, found with :mod:`importlib.resources`
(so a wheel in site-packages and an editable install of the repository
behave alike; in the repository they are its top-level ``scenarios/`` and
``static/`` folders, mapped into the package by ``pyproject.toml``):

- :func:`shipped_scenario_dir`: the paper's scenarios;
- :func:`static_dir`: the landing page's files.

The user's, in one data folder per user (:func:`data_dir`;
``~/.local/share/quadavoid`` on Linux, by :mod:`platformdirs`):

- ``<data>/scenarios/``: scenarios the user saves (:func:`user_scenario_dir`);
- ``<data>/runs.sqlite``: the run store and the API's batch jobs.

Each has an override: ``--data`` or ``$QUADAVOID_DATA`` for the data folder,
``--scenario-dir`` or ``$QUADAVOID_SCENARIOS`` for the saved scenarios.
"""

from __future__ import annotations

import argparse
import os
from importlib.resources import files
from pathlib import Path

import platformdirs

from .errors import QuadavoidError

__all__ = ["APP_NAME", "data_dir", "user_scenario_dir", "scenario_dir", "shipped_scenario_dir", "static_dir"]

APP_NAME = "quadavoid"
"""The name of the per-user data folder."""


def data_dir() -> Path:
    """``$QUADAVOID_DATA``, else the per-user data folder (``~/.local/share/quadavoid`` on Linux)."""
    env = os.environ.get("QUADAVOID_DATA")
    return Path(env) if env else Path(platformdirs.user_data_dir(APP_NAME, appauthor=False))


def user_scenario_dir(data: str | os.PathLike[str] | None = None) -> Path:
    """``$QUADAVOID_SCENARIOS``, else ``scenarios/`` in ``data`` (default :func:`data_dir`)."""
    env = os.environ.get("QUADAVOID_SCENARIOS")
    if env:
        return Path(env)
    return (Path(data) if data is not None else data_dir()) / "scenarios"


def scenario_dir(args: argparse.Namespace) -> Path:
    """The user's scenarios folder for a command line's parsed ``args``: its
    ``--scenario-dir`` if given, else :func:`user_scenario_dir` of its ``--data``."""
    return args.scenario_dir if args.scenario_dir is not None else user_scenario_dir(args.data)


def _package_dir(package: str) -> Path:
    """The folder of a data package of quadavoid, as a real path."""
    folder = files(package)
    path = Path(str(folder))
    if not path.is_dir():  # a zipped install: not something pip or pipx make
        raise QuadavoidError(f"the package data {package} is not a folder on disk ({folder})")
    return path


def shipped_scenario_dir() -> Path:
    """The folder of the scenarios shipped with the package (read-only)."""
    return _package_dir("quadavoid_app.scenarios")


def static_dir() -> Path:
    """The folder of the landing page's files shipped with the package (read-only)."""
    return _package_dir("quadavoid_app.static")
