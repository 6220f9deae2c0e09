"""A batch study on a Dask cluster: generate a suite, run it, print the summary.

Run: ``python examples/batch_dask.py [SCHEDULER]`` with ``pip install -e '.[batch]'``.
Without a scheduler address (``tcp://host:port``) it starts a ``LocalCluster`` of one worker
process per core. Rerunning resumes from ``batch_dask.jsonl``; delete it to start over.
"""

from __future__ import annotations

import sys
from pathlib import Path

from uniplan.batch import DaskBackend, run_batch, summarise, summary_table, tasks_for
from uniplan.suites import generate

if __name__ == "__main__":  # Dask starts worker processes that import this file
    scheduler = sys.argv[1] if len(sys.argv) > 1 else "local"
    count = int(sys.argv[2]) if len(sys.argv) > 2 else 4
    scenarios = generate(["seed", "random-medium", "narrow"], seed=0, count=count)
    output = Path("batch_dask.jsonl")
    outcome = run_batch(tasks_for(scenarios, ["optimal"]), output, DaskBackend(scheduler))
    print(f"{len(outcome.written)} planned now, {outcome.skipped} already done")
    print(summary_table(summarise(outcome.records)))
