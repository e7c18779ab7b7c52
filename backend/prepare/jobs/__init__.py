"""Orchestration: long work (ingest, detection, training, sweeps, replays) as jobs.

A request only enqueues a row in ``jobs``; :func:`run_worker` claims queued rows one at a
time and runs the handler registered for the job's kind. No stage imports this package; it
calls the stages.

- :mod:`prepare.jobs._queue`: the job rows, claiming, progress, cancel, recovery.
- :mod:`prepare.jobs._params`: each job kind's parameters, one model each.
- :mod:`prepare.jobs._handlers`: ingest, demo, detection, operating point, deployment.
- :mod:`prepare.jobs._operating`: the operating point chosen by recall, per site.
- :mod:`prepare.jobs._training`: training and sweeps.
- :mod:`prepare.jobs._triggers`: what queues jobs by itself (the demo, retrain-after-labels).
- :mod:`prepare.jobs._worker`: the worker loop.
"""

from prepare.jobs import _handlers, _operating, _training  # noqa: F401  (they register handlers)
from prepare.jobs._handlers import ingest_then_detect
from prepare.jobs._operating import (
    AfterLabels,
    after_import,
    after_labels,
    detect_and_queue,
    maybe_recalibrate,
    recalibrate_sites,
    threshold_for,
)
from prepare.jobs._params import (
    DemoParams,
    DeployParams,
    DetectParams,
    ImportLabelsParams,
    IngestParams,
    OperatingPointParams,
    SweepParams,
    TrainParams,
)
from prepare.jobs._queue import (
    HANDLERS,
    MAX_ATTEMPTS,
    STALE_AFTER_S,
    TERMINAL,
    Cancelled,
    Handler,
    Job,
    JobContext,
    JobParams,
    Registered,
    cancel,
    claim_next,
    enqueue,
    finish,
    get_job,
    handler,
    job_to_dict,
    list_jobs,
    recover,
    watch,
)
from prepare.jobs._supervisor import Supervisor, worker_state
from prepare.jobs._training import SWEEPS, queue_training, train_params
from prepare.jobs._triggers import (
    DEMO_MINUTES,
    DEMO_PARTS,
    demo_part,
    maybe_retrain,
    queue_demo_if_empty,
)
from prepare.jobs._worker import MAX_TRACE_CHARS, RECOVER_EVERY_S, run_one, run_worker

__all__ = [
    "DEMO_MINUTES",
    "DEMO_PARTS",
    "HANDLERS",
    "Job",
    "MAX_ATTEMPTS",
    "MAX_TRACE_CHARS",
    "RECOVER_EVERY_S",
    "STALE_AFTER_S",
    "SWEEPS",
    "Supervisor",
    "TERMINAL",
    "Cancelled",
    "DemoParams",
    "DeployParams",
    "DetectParams",
    "Handler",
    "ImportLabelsParams",
    "IngestParams",
    "JobContext",
    "JobParams",
    "OperatingPointParams",
    "Registered",
    "SweepParams",
    "TrainParams",
    "AfterLabels",
    "after_import",
    "after_labels",
    "cancel",
    "claim_next",
    "demo_part",
    "detect_and_queue",
    "enqueue",
    "finish",
    "get_job",
    "handler",
    "ingest_then_detect",
    "job_to_dict",
    "list_jobs",
    "maybe_recalibrate",
    "maybe_retrain",
    "queue_demo_if_empty",
    "recalibrate_sites",
    "recover",
    "run_one",
    "run_worker",
    "threshold_for",
    "queue_training",
    "train_params",
    "watch",
    "worker_state",
]
