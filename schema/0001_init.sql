-- Runs: one ingested log file. Arrays live in files under $PREPARE_DATA_DIR/runs/<id>/.
CREATE TABLE runs (
    id              INTEGER PRIMARY KEY,
    sha256          TEXT NOT NULL UNIQUE,       -- idempotency: the same file is the same run
    file_name       TEXT NOT NULL,              -- as uploaded; shown, never used as a path
    format          TEXT NOT NULL,              -- mcap | ros1bag | ros2db3 | csv
    site            TEXT,
    source_topic    TEXT,                       -- the joint-state channel read
    samples         INTEGER NOT NULL,           -- raw samples kept
    start_ns        INTEGER NOT NULL,           -- first raw stamp (log clock)
    end_ns          INTEGER NOT NULL,           -- last raw stamp + 1: runs are half-open
    duration_ns     INTEGER NOT NULL,
    model_clock_ns  INTEGER NOT NULL,           -- period of the uniform model clock
    model_samples   INTEGER NOT NULL,
    signals_present TEXT NOT NULL,              -- JSON list of measured signal names
    signals_derived TEXT NOT NULL,              -- JSON list of signals derived (velocity from position)
    has_base_pose   INTEGER NOT NULL DEFAULT 0,
    warnings        TEXT NOT NULL DEFAULT '[]', -- JSON list of what ingest repaired
    status          TEXT NOT NULL DEFAULT 'ready',
    created_at      TEXT NOT NULL
);
CREATE INDEX runs_site ON runs(site);

-- Jobs: long work done by the worker process, never in a request.
CREATE TABLE jobs (
    id          INTEGER PRIMARY KEY,
    kind        TEXT NOT NULL,                  -- ingest | ...
    status      TEXT NOT NULL DEFAULT 'queued', -- queued | running | done | failed | cancelled
    params      TEXT NOT NULL DEFAULT '{}',     -- JSON
    progress    REAL NOT NULL DEFAULT 0,        -- 0..1
    stage       TEXT NOT NULL DEFAULT '',       -- what it is doing now, for the UI
    result      TEXT,                           -- JSON, when done
    error       TEXT,                           -- JSON {code, message, detail}, when failed
    attempts    INTEGER NOT NULL DEFAULT 0,     -- times a worker has started it
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    worker_pid  INTEGER,
    heartbeat_at REAL,                          -- unix seconds of the last progress report
    created_at  TEXT NOT NULL,
    started_at  TEXT,
    finished_at TEXT
);
CREATE INDEX jobs_status ON jobs(status, id);
