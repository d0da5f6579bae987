"""Running trials and experiments, and turning their records into curves and figures."""

from hierarl.experiments.compare import (ComparisonSpec, builtin_spec, load_comparison,
                                         run_comparison)
from hierarl.experiments.plots import plot_efficiency
from hierarl.experiments.report import write_report
from hierarl.experiments.results import ConfigResult, group_results, results_table, store_status
from hierarl.experiments.stats import (BlockStats, Interval, block_statistics, iqm, p_below,
                                       probability_of_improvement, stratified_bootstrap_ci)
from hierarl.experiments.spec import ExperimentSpec, RunConfig, expand, json_schema, load_spec
from hierarl.experiments.store import RunRecord, RunStore, RunWriter, read_run, run_id
from hierarl.experiments.callbacks import Callback, CallbackList
from hierarl.experiments.document import Document
from hierarl.experiments.engine import Cell, RunOutcome, SweepResult, execute
from hierarl.experiments.procedures import (PROCEDURES, Procedure, Summary, load_experiment,
                                            procedure, run_experiment, run_experiments,
                                            summarize, write_summary)
from hierarl.experiments.seeds import generator, stream
from hierarl.experiments.trials import TrialRun, TrialsResult, block_means, run_trials

__all__ = [
    "BlockStats", "Interval", "block_statistics", "iqm", "p_below", "probability_of_improvement",
    "stratified_bootstrap_ci", "RunRecord", "RunStore", "RunWriter", "read_run", "run_id",
    "ExperimentSpec", "RunConfig", "expand", "json_schema", "load_spec",
    "TrialRun", "TrialsResult", "block_means", "run_trials", "plot_efficiency",
    "ComparisonSpec", "builtin_spec", "load_comparison", "run_comparison", "write_report",
    "ConfigResult", "group_results", "results_table", "store_status",
    "Callback", "CallbackList", "Document", "Cell", "RunOutcome", "SweepResult", "execute",
    "PROCEDURES", "Procedure", "Summary", "load_experiment", "procedure", "run_experiment",
    "run_experiments", "summarize", "write_summary", "generator", "stream",
]

from hierarl.experiments.results import COST_REDUCTION, EFFICIENCY, QUALITIES, Quality, quality_of

__all__ += ["COST_REDUCTION", "EFFICIENCY", "QUALITIES", "Quality", "quality_of"]
