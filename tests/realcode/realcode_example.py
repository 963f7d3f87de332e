"""The committed real-code example the tests drive (scenarios/realcode): the controller source, its
map and the Case A scenario that runs it. A module of its own, not conftest.py, so that test files
can import these paths: `from conftest import ...` resolves to whichever conftest another test
directory put on sys.path first when several directories run in one pytest command."""
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "scenarios" / "realcode"
SOURCE = EXAMPLE / "gfl_controller.c"
MAP = EXAMPLE / "gfl_controller.toml"
SCENARIO = EXAMPLE / "case_a_dll.toml"
