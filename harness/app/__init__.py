"""The application layer: the `cosim` commands that drive the engine (`harness.master`) from the
scenario front end (`harness.scenario`) and hand results to `harness.results` and
`harness.analysis`. Nothing below this package imports it."""
