import pytest

from realcode_example import MAP, SOURCE


@pytest.fixture(scope="session")
def gfl_dll():
    """The test controller built from its Windows-style source (cached by content)."""
    from harness.realcode.source import build_source
    return build_source(SOURCE, [])


@pytest.fixture(scope="session")
def gfl_fmu(tmp_path_factory, gfl_dll):
    """The test controller wrapped with its map (scenarios/realcode/gfl_controller.toml)."""
    from harness.cli import main
    out = tmp_path_factory.mktemp("wrapped") / "GFL.fmu"
    assert main(["wrap-dll", "--source", str(SOURCE), "--map", str(MAP), "-o", str(out)]) == 0
    return out
