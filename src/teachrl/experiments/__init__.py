"""The paper's experiment (section 4) and its report: conditions, repetitions, backends.

:func:`~teachrl.experiments.runner.run_experiment` runs a
:class:`~teachrl.experiments.paper.PaperConfig` on a backend
(:data:`~teachrl.experiments.backends.BACKENDS`) and writes the report
(:mod:`teachrl.experiments.report`).
"""

from teachrl.experiments.paper import EXPERIMENT_CONDITIONS, PaperConfig, run_repetition
from teachrl.experiments.runner import ExperimentResult, run_experiment

__all__ = [
    "EXPERIMENT_CONDITIONS",
    "ExperimentResult",
    "PaperConfig",
    "run_experiment",
    "run_repetition",
]
