"""`cosim compare RESULTS_DIR...`: errors of co-simulation runs against the monolithic reference.

The runs' scenarios are read by the front end (`harness.scenario`) and judged by
`harness.analysis.compare`: one row per (communication step, variable) with the max and RMS
error and the observed convergence order between successive steps.
"""
from __future__ import annotations

from pathlib import Path


def add_arguments(parser) -> None:
    parser.add_argument("results", nargs="+", type=Path, metavar="RESULTS_DIR",
                        help="result folders of `cosim run` (of one scenario, several steps)")
    parser.add_argument("--scenario", type=Path, help="scenario file (default: from summary.json)")
    parser.add_argument("--variables", default="f_pll,delta",
                        help="converter variables to compare, comma-separated (default f_pll,delta)")


def run(args) -> int:
    from harness.analysis.compare import error_table
    from harness.scenario.powersystem import power_system_of

    table = error_table(args.results, power_system_of, args.scenario, args.variables.split(","))
    print(table.to_markdown(index=False, floatfmt=".4g") if _has_tabulate()
          else table.to_string(index=False))
    return 0


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
    except ImportError:
        return False
    return True
