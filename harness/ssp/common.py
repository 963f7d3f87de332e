"""Names shared by the SSP writer and reader: namespaces, the GridSync annotation, the error."""
from __future__ import annotations

from harness.errors import UserError

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
#: libcosim's annotation for the co-simulation algorithm (fixed step size)
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
#: GridSync's own annotation: a JSON document with what SSP 1.0 has no element for
GRIDSYNC_ANNOTATION = "org.gridsync.system"
GRIDSYNC = "https://gridsync.org/SSP/1"
SSD_FILE = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
SCENARIO_RESOURCE = "resources/gridsync/scenario.json"

NAMESPACES = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP, "gs": GRIDSYNC}


class SspError(UserError):
    """An SSP file that cannot be written or read; the message names the file and element."""


def q(prefix: str, tag: str) -> str:
    """The qualified ElementTree tag, e.g. q('ssd', 'System')."""
    return f"{{{NAMESPACES[prefix]}}}{tag}"


def real_text(x: float) -> str:
    """A float as text that reads back to the same double (the round trip is bit-identical)."""
    return repr(float(x))
