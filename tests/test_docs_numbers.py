"""The README's seed-run table is the run's (issue 14: docs whose numbers are true)."""

from __future__ import annotations

from docs_numbers import agrees, code_block_after

import robin_pin
from robin_pin.runs import format_summaries, run_scenario, summarize


def test_agrees_reads_the_precision_of_what_is_written():
    assert agrees("2.1e-3", 0.00214) and not agrees("2.1e-3", 0.00216)
    assert agrees("6.0", 6.049) and not agrees("6.0", 6.051)
    assert agrees("13", 13.4) and not agrees("13", 12.4)


def test_readme_seed_run_table_is_what_the_seed_run_prints():
    """README: the table under 'The seed run' is the output of ``jog_demo.py --no-viewer
    --script``, digit for digit."""
    scenario = robin_pin.load_scenario("seed")
    robot = scenario.load_robot()
    table = format_summaries(
        [summarize(run_scenario(scenario, optimize, robot)) for optimize in (True, False)]
    )
    written = code_block_after("README.md", "scripts/jog_demo.py --no-viewer --script`):")
    assert written.strip() == table.strip()
