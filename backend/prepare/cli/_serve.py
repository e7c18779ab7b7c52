"""`prepare serve` and `prepare worker`: the web app and the job worker."""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
import threading

from prepare.settings import Settings


def add_commands(sub, commands: dict) -> None:
    """Add this module's sub-commands to ``sub`` and their functions to ``commands``."""
    s = sub.add_parser(
        "serve", help="start the web app (and a worker) on PREPARE_HOST:PREPARE_PORT"
    )
    s.add_argument("--host", help="address to bind (default: PREPARE_HOST, 127.0.0.1)")
    s.add_argument("--port", type=int, help="port (default: PREPARE_PORT, 8000)")
    s.add_argument("--no-worker", action="store_true", help="do not start a worker process")

    w = sub.add_parser("worker", help="run queued jobs (ingest, ...) until stopped")
    w.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)
    w.add_argument(
        "--supervised",
        action="store_true",
        help="run the worker as a child that is restarted when it dies and stopped when its "
        "job runs past its time limit (as `prepare serve` does; docker-compose.yml's worker)",
    )
    commands.update({"serve": _serve, "worker": _worker})


def _worker(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.jobs import Supervisor, run_worker

    print(f"worker: running jobs from {settings.db_path}", flush=True)
    if not args.supervised:
        run_worker(settings, parent_pid=args.parent_pid)
        return 0
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    supervisor = Supervisor(settings).start()
    try:
        stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        supervisor.stop()
    return 0


def _serve(args: argparse.Namespace, settings: Settings) -> int:

    # here, not at the top: `prepare --help` loads none of the pipeline
    import uvicorn

    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.api import create_app

    host, port = args.host or settings.host, args.port or settings.port
    # the app must know the address it is bound to: it picks the default allowed Hosts
    settings = dataclasses.replace(settings, host=host, port=port)
    app = create_app(settings)
    _first_start(settings)
    worker = None
    if settings.worker and not args.no_worker:
        # here, not at the top: `prepare --help` loads none of the pipeline
        from prepare.jobs import Supervisor

        # uvicorn re-raises SIGTERM after shutting down, so `finally` may never run: the worker
        # also watches its parent and stops when serve is gone.
        worker = Supervisor(settings).start()
    print(
        f"PrePARE Annotator: http://{host}:{port}/  (data in {settings.data_dir.resolve()})",
        flush=True,
    )
    # The event loop and the thread pool share the GIL; at the default 5 ms switch interval a
    # request that is ready waits up to 5 ms per hand-over while another thread runs.
    sys.setswitchinterval(0.0005)
    try:
        trusted = settings.trusted_proxies.strip()
        uvicorn.run(
            app,
            host=host,
            port=port,
            log_level="warning",
            proxy_headers=bool(trusted),
            forwarded_allow_ips=trusted or None,
        )
    finally:
        if worker is not None:
            worker.stop()
    return 0


def _first_start(settings: Settings) -> None:
    """Print the model in use; on a first start create the admin and queue the demo log."""
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.auth import ensure_admin
    from prepare.db import connect
    from prepare.jobs import DEMO_MINUTES, DEMO_PARTS, queue_demo_if_empty
    from prepare.robot.spot import menagerie_dir, model_source

    print(f"Spot model: {model_source()} ({menagerie_dir()[1]})", flush=True)
    db = connect(settings)
    try:
        once = ensure_admin(db)
        job = queue_demo_if_empty(db) if settings.demo else None
    finally:
        db.close()
    if once:
        print(
            f"first start: created user 'admin' with the one-time password {once} (shown "
            "once; change it at first login)",
            flush=True,
        )
    if settings.demo_login:
        print(
            "demo log-in is on: a browser on this machine that opens the app by a loopback "
            "name is logged in as the demo lead, for as long as this process runs "
            "(PREPARE_DEMO_LOGIN=false turns it off)",
            flush=True,
        )
    if job is not None:
        print(
            f"first start: queued job {job} to simulate {DEMO_MINUTES:g} minutes of demo logs "
            f"of Spot walking (a first part of {_minutes(DEMO_PARTS[0][0])} first) and ingest "
            "them (PREPARE_DEMO=false skips this)",
            flush=True,
        )


def _minutes(m: float) -> str:
    return f"{m * 60:g} s" if m < 1 else f"{m:g} min"
