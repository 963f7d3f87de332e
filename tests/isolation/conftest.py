"""Vendor-like FMUs (hand-written C, built once per test run) and scenario files around them."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from vendor_fmu import build_vendor_fmu  # noqa: E402


@pytest.fixture(scope="session")
def acme(tmp_path_factory) -> Path:
    return build_vendor_fmu(tmp_path_factory.mktemp("acme") / "acme.fmu")


@pytest.fixture(scope="session")
def acme_once(tmp_path_factory) -> Path:
    return build_vendor_fmu(tmp_path_factory.mktemp("acme_once") / "acme_once.fmu", once=True)


@pytest.fixture(scope="session")
def acme_heavy(tmp_path_factory) -> Path:
    """Another binary of the same model: 50 substeps per step."""
    return build_vendor_fmu(tmp_path_factory.mktemp("acme_heavy") / "acme_heavy.fmu", substeps=50)
