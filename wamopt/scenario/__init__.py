"""Scenario files and the ``wamopt run`` scenario runner (the paper's §4.2 experiment).

:mod:`.config` (TOML schema, validation, ``--set`` overrides) → :mod:`.path` (the
demonstrated path) → :mod:`.runner` (collision-free start, gradient descent, final python-fcl
check, result files).
"""

from wamopt.scenario.config import (
    ScenarioConfig,
    apply_overrides,
    describe,
    load_scenario,
    parse_scenario,
)
from wamopt.scenario.path import demonstrated_path
from wamopt.scenario.runner import (
    ScenarioRun,
    Setup,
    format_summary,
    prepare,
    prepare_figure,
    run_scenario,
    write_results,
)

__all__ = [
    "ScenarioConfig",
    "ScenarioRun",
    "Setup",
    "apply_overrides",
    "demonstrated_path",
    "describe",
    "format_summary",
    "load_scenario",
    "parse_scenario",
    "prepare",
    "prepare_figure",
    "run_scenario",
    "write_results",
]
