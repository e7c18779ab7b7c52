-- Model versions: each training job that finishes registers one. Files live under
-- $PREPARE_DATA_DIR/models/<version>/ and are written to a temporary folder, then renamed.
CREATE TABLE models (
    id              INTEGER PRIMARY KEY,
    version         TEXT NOT NULL UNIQUE,        -- m0001, m0002, ...
    job_id          INTEGER REFERENCES jobs(id),
    preset          TEXT NOT NULL,               -- fast | paper
    history_ms      INTEGER NOT NULL,
    lookahead_ms    INTEGER NOT NULL,
    params          TEXT NOT NULL,               -- JSON: the grid point chosen
    metrics         TEXT NOT NULL,               -- JSON: both splits, importance, ablation, ...
    spec            TEXT NOT NULL,               -- JSON: prepare.features.FeatureSpec
    label_snapshot  TEXT NOT NULL,
    runs            TEXT NOT NULL,               -- JSON list of run ids trained on
    rows            INTEGER NOT NULL,
    train_seconds   REAL NOT NULL,
    code_version    TEXT NOT NULL,
    files           TEXT NOT NULL,               -- JSON {format: {name, bytes, sha256}}
    active          INTEGER NOT NULL DEFAULT 0,  -- at most one row has 1
    activated_at    TEXT,
    created_at      TEXT NOT NULL
);
CREATE UNIQUE INDEX models_one_active ON models(active) WHERE active = 1;

-- Experiments: sweeps of history length or look-ahead (the paper's figures).
CREATE TABLE experiments (
    id          INTEGER PRIMARY KEY,
    kind        TEXT NOT NULL,                   -- history | lookahead
    job_id      INTEGER REFERENCES jobs(id),
    preset      TEXT NOT NULL,
    points      TEXT NOT NULL,                   -- JSON list of {x_ms, full: {...}, ablated: {...}}
    created_at  TEXT NOT NULL
);
