-- foreign_keys: off
-- Issue 41: the robot is part of a run's identity. The same file ingested for another robot
-- is another run, so sha256 alone is no longer unique: (sha256, robot) is. SQLite cannot drop
-- a column's UNIQUE, so the table is rebuilt (SQLite's documented procedure: with foreign
-- keys off, copy, drop, rename; the runner checks foreign_key_check before it commits). Every
-- existing run was Spot's, with the robot_model it has.
CREATE TABLE runs_new (
    id              INTEGER PRIMARY KEY,
    sha256          TEXT NOT NULL,              -- the file's digest
    robot           TEXT NOT NULL DEFAULT 'boston_dynamics_spot', -- prepare.robot.ROBOTS
    robot_sha256    TEXT,                       -- the robot's model file (NULL: built-in)
    joint_names     TEXT NOT NULL DEFAULT '{}', -- JSON: canonical joint -> the log's name
    file_name       TEXT NOT NULL,
    format          TEXT NOT NULL,
    site            TEXT,
    source_topic    TEXT,
    samples         INTEGER NOT NULL,
    start_ns        INTEGER NOT NULL,
    end_ns          INTEGER NOT NULL,
    duration_ns     INTEGER NOT NULL,
    model_clock_ns  INTEGER NOT NULL,
    model_samples   INTEGER NOT NULL,
    signals_present TEXT NOT NULL,
    signals_derived TEXT NOT NULL,
    has_base_pose   INTEGER NOT NULL DEFAULT 0,
    warnings        TEXT NOT NULL DEFAULT '[]',
    status          TEXT NOT NULL DEFAULT 'ready',
    created_at      TEXT NOT NULL,
    robot_model     TEXT NOT NULL DEFAULT 'fallback',
    UNIQUE (sha256, robot)                      -- idempotency: the same file and robot
);
INSERT INTO runs_new (id, sha256, file_name, format, site, source_topic, samples, start_ns,
    end_ns, duration_ns, model_clock_ns, model_samples, signals_present, signals_derived,
    has_base_pose, warnings, status, created_at, robot_model)
SELECT id, sha256, file_name, format, site, source_topic, samples, start_ns, end_ns,
    duration_ns, model_clock_ns, model_samples, signals_present, signals_derived,
    has_base_pose, warnings, status, created_at, robot_model FROM runs;
DROP TABLE runs;
ALTER TABLE runs_new RENAME TO runs;
CREATE INDEX runs_site ON runs(site);
CREATE TRIGGER stats_runs_insert AFTER INSERT ON runs
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_runs_update AFTER UPDATE ON runs
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_runs_delete AFTER DELETE ON runs
BEGIN UPDATE stats_version SET n = n + 1; END;
