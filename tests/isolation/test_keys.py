"""The new scenario keys: bad values stop before running (exit 2, file:line and key named)."""
from __future__ import annotations

from harness.cli import main

from vendor_fmu import scenario


def test_bad_isolation_and_timeout_values_name_file_line_and_key(tmp_path, acme, capsys):
    path = scenario(tmp_path, acme, simulation='isolation = "sandbox"\nstep_timeout = -1')
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert ("scenario.toml:14: simulation.isolation: expected 'auto', 'process' or 'none', "
            "got 'sandbox' (string)") in err
    assert "scenario.toml:15: simulation.step_timeout: expected greater than 0, got -1" in err
    assert not (tmp_path / "out").exists()


def test_bad_component_isolation_names_the_component(tmp_path, acme, capsys):
    path = scenario(tmp_path, acme)
    path.write_text(path.read_text().replace('name = "acme1"\n', 'name = "acme1"\nisolation = "proces"\n'))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert ("scenario.toml:3: components[0]('acme1').isolation: expected 'process' or 'none', "
            "got 'proces' (string)") in err
    assert not (tmp_path / "out").exists()
