"""Fixtures of the io tests."""

from __future__ import annotations

import pytest

from lapsim.io import input_cache


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """The input cache's entries go to a folder of the test's own (lapsim.io.input_cache)."""
    where = tmp_path / "inputs"
    monkeypatch.setattr(input_cache, "_folder", lambda: where)
    monkeypatch.setattr(input_cache, "_UNPACKED", {})
    return where
