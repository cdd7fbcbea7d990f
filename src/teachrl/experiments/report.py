"""The report of the paper's experiment: what ``teachrl experiment paper`` writes.

Its parts: :mod:`~teachrl.experiments.metrics` (convergence and its clock),
:mod:`~teachrl.experiments.summary` (``results.json``) and :mod:`~teachrl.experiments.render`
(Figure 5 and the tables).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from teachrl.experiments.paper import PaperConfig
from teachrl.experiments.records import RepetitionRecord
from teachrl.experiments.render import (
    interventions_markdown,
    plot_figure5,
    report_markdown,
    table2_markdown,
    tests_markdown,
)
from teachrl.experiments.summary import summarize


def write_report(
    config: PaperConfig, records: Sequence[RepetitionRecord], wall_time: float | None = None
) -> dict[str, Any]:
    """Write ``figure5.png``, ``table2.md``, ``tests.md``, ``interventions.md``, ``report.md``,
    ``results.json`` and the final policies (``policies/``) to ``config.out``; return the
    results."""
    from teachrl.storage.files import write_json_atomic
    from teachrl.tasks import get_task

    out = config.out
    task = get_task(config.task)
    paper = task.paper_figures  # the paper's figures are of pick-and-place
    results = summarize(config, records, wall_time, paper)
    plot_figure5(results["curves"], out / "figure5.png")
    (out / "table2.md").write_text(table2_markdown(results, paper), encoding="utf-8")
    (out / "tests.md").write_text(tests_markdown(results, paper), encoding="utf-8")
    (out / "interventions.md").write_text(interventions_markdown(results, paper), encoding="utf-8")
    (out / "report.md").write_text(report_markdown(config, results, task), encoding="utf-8")
    for record in records:
        if record.policy:
            name = f"{record.condition}-{record.rep:02d}.json"
            write_json_atomic(out / "policies" / name, record.policy)
    write_json_atomic(out / "results.json", json.loads(json.dumps(results, default=str)))
    return results
