"""Vendor-like FMUs (hand-written C, built once per session) and scenario files around them."""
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


def scenario(folder: Path, fmu: Path, *, instances: dict[str, dict] | None = None,
             simulation: str = "", extra: str = "") -> Path:
    """A generic scenario: acme instances (name -> parameters), each driven by a step of its
    input u from 0 to 1 at t = 0.1 s, run to 1 s in steps of 1 ms."""
    instances = instances or {"acme1": {}}
    text = []
    for name, params in instances.items():
        params = {"u": 0.0, **params}
        iso = params.pop("isolation", None)
        body = ", ".join(f"{k} = {v!r}" for k, v in params.items())
        text.append(f'[[components]]\nname = "{name}"\nfmu = "{fmu}"\nparameters = {{ {body} }}\n'
                    + (f'isolation = "{iso}"\n' if iso else ""))
        text.append(f'[[events]]\ntime = 0.1\ntarget = "{name}.u"\nvalue = 1.0\n')
    text.append(f"[simulation]\nstop = 1.0\nstep = 1e-3\n{simulation}\n{extra}")
    path = folder / "scenario.toml"
    path.write_text("\n".join(text))
    return path
