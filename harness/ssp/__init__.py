"""SSP 1.0 (System Structure and Parameterization) in and out.

`harness.ssp.write` turns a compiled scenario into an `.ssp` archive (`SystemStructure.ssd` at
its root, the FMUs under `resources/`); `harness.ssp.read` turns an `.ssp` archive or folder back
into the generic `harness.master.system.System` the master runs. What GridSync needs beyond the
standard (contract port names, the master's options, events, the power system for the verdicts)
travels in one annotation of type `org.gridsync.system`, which other tools ignore; the standard
elements alone describe a system another master (libcosim) runs. `harness/ssp/README.md` lists
what is written, what is read and what is refused.
"""
