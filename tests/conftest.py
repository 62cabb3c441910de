"""Tests never touch the user's cache folder: representation images go to one temporary cache."""

import os
import tempfile

os.environ.setdefault("NATURAL_CONTROL_CACHE", tempfile.mkdtemp(prefix="natural-control-test-cache-"))

import pytest


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory):
    """The output folder of one ``reproduce --scale quick`` (minutes; shared by the report tests)."""
    from natural_control.cli import main

    out = tmp_path_factory.mktemp("reproduce-quick")
    assert main(["reproduce", "--scale", "quick", "--out", str(out), "--no-progress"]) == 0
    return out
