"""The master tests' FMUs and recorder (tests/master/conftest.py)."""
from master.conftest import fmu, recorder  # noqa: F401
