"""Running trials and experiments, and turning their records into curves and figures."""

from hierarl.experiments.plots import plot_efficiency
from hierarl.experiments.trials import (EXECUTORS, TrialRun, TrialsResult, block_means,
                                       run_trials)

__all__ = ["EXECUTORS", "TrialRun", "TrialsResult", "block_means", "run_trials", "plot_efficiency"]
