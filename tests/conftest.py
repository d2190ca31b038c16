"""Shared fixtures: tests run in a temporary directory (MuJoCo may write MUJOCO_LOG.TXT)."""

from __future__ import annotations

import os

import pytest

import posture_mj as pm


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    yield


@pytest.fixture(scope="session")
def dip():
    return pm.load_model("dip_platform")


def pytest_report_header(config):
    return f"posture_mj from {os.path.dirname(pm.__file__)}"
