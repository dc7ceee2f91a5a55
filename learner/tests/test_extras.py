"""A command whose optional dependency (an extra of the wheel) is missing says which extra to
install, instead of ending in a ``ModuleNotFoundError`` traceback."""

from __future__ import annotations

import sys

import pytest

from lookout.commands import cli
from lookout.commands.extras import ExtraMissing, optional_import


def test_a_missing_optional_module_names_its_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "onnx", None)  # as if onnx were not installed
    with pytest.raises(ExtraMissing, match=r"lookout export needs onnx, .*pip install 'lookout\[export\]'"):
        optional_import("onnx", "lookout export")
    monkeypatch.setitem(sys.modules, "imageio", None)
    with pytest.raises(ExtraMissing, match=r"pip install 'lookout\[report\]'"):
        optional_import("imageio.v3", "lookout report")


def test_an_installed_optional_module_is_returned() -> None:
    assert optional_import("numpy", "lookout export").__name__ == "numpy"


def test_lookout_export_without_the_export_extra_says_what_to_install(monkeypatch, capsys, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "onnx", None)
    assert cli.main(["export", str(tmp_path / "run"), "--out", str(tmp_path / "policy.onnx")]) == 1
    err = capsys.readouterr().err
    assert "pip install 'lookout[export]'" in err and "Traceback" not in err
