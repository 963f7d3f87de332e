"""FMU access: open and check FMI 2.0 and FMI 3.0 co-simulation FMUs (FMI 3.0 through an adapter
that presents the FMI 2.0 functions), instantiate them, call them fast."""
from harness.fmu.archive import FmuArchive, FmuStore, Variable, check_fmu
from harness.fmu.errors import FmuCallError, FmuCheckError, FmuProcessError, UnknownVariableError
from harness.fmu.instance import Instance

__all__ = ["FmuArchive", "FmuStore", "Variable", "check_fmu", "FmuCallError", "FmuCheckError",
           "FmuProcessError", "UnknownVariableError", "Instance"]
