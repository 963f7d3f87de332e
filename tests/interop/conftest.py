import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from interop_models import build  # noqa: E402


@pytest.fixture(scope="session")
def vendor_twins(tmp_path_factory):
    """(FMI 2.0, FMI 3.0) builds of the same vendor converter (tests/interop/models)."""
    dest = tmp_path_factory.mktemp("twins")
    return build("pythonfmu", "VendorConverter2.py", dest), build("pythonfmu3", "VendorConverter3.py", dest)
