"""The package's layers hold: ``lint-imports`` with the contracts of pyproject.toml."""

import importlib
from pathlib import Path

import pytest
from importlinter import cli

import grains_lite

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_kept(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    monkeypatch.syspath_prepend(str(ROOT))
    code = cli.lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True)
    assert code == 0, capsys.readouterr().out


def test_old_module_paths_say_where_they_moved():
    for old, new in grains_lite.MOVED.items():
        with pytest.raises(
            ModuleNotFoundError, match=f"grains_lite.{old} moved to grains_lite.{new}"
        ):
            importlib.import_module(f"grains_lite.{old}")
        importlib.import_module(f"grains_lite.{new}")
    with pytest.raises(ImportError, match="moved to grains_lite.scenes.format"):
        from grains_lite import scene  # noqa: F401
    with pytest.raises(ModuleNotFoundError, match="split by layer"):
        importlib.import_module("grains_lite.model.variants")
