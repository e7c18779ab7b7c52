-- Detection runs: each scoring of a run; the newest one of a run is the active one.
CREATE TABLE detections (
    id              INTEGER PRIMARY KEY,
    run_id          INTEGER NOT NULL REFERENCES runs(id),
    detector        TEXT NOT NULL,
    params          TEXT NOT NULL,             -- JSON: contamination or threshold, window, ...
    frames          INTEGER NOT NULL,          -- model-clock ticks of the run
    frames_in_items INTEGER NOT NULL,          -- ticks inside anomaly items
    active          INTEGER NOT NULL DEFAULT 1,
    created_at      TEXT NOT NULL
);
CREATE INDEX detections_run ON detections(run_id, active);

-- Review items: [start_ns, end_ns) on the log's clock. kind is hidden from annotators.
CREATE TABLE items (
    id            INTEGER PRIMARY KEY,
    detection_id  INTEGER NOT NULL REFERENCES detections(id),
    run_id        INTEGER NOT NULL REFERENCES runs(id),
    start_ns      INTEGER NOT NULL,
    end_ns        INTEGER NOT NULL,
    score         REAL NOT NULL,
    kind          TEXT NOT NULL,               -- anomaly | audit (a blind sample of "normal")
    needs_labels  INTEGER NOT NULL DEFAULT 1,  -- 2 for double labelling
    rank_random   REAL NOT NULL,               -- fixed random key for the "random" order
    p_slip        REAL,                        -- set by a trained model, for re-ranking
    active        INTEGER NOT NULL DEFAULT 1,
    CHECK (end_ns > start_ns)
);
CREATE INDEX items_queue ON items(active, run_id, score);

-- Who holds an item now. One row per item at most: two annotators never hold the same item.
CREATE TABLE leases (
    item_id     INTEGER PRIMARY KEY REFERENCES items(id),
    annotator   TEXT NOT NULL,
    claimed_at  REAL NOT NULL,                 -- unix seconds
    expires_at  REAL NOT NULL
);

-- Label events, append-only: the current label of (annotator, run, range) is its latest event.
CREATE TABLE label_events (
    id              INTEGER PRIMARY KEY,
    run_id          INTEGER NOT NULL REFERENCES runs(id),
    item_id         INTEGER REFERENCES items(id),   -- the item shown, for the record only
    start_ns        INTEGER NOT NULL,               -- the range the label is about
    end_ns          INTEGER NOT NULL,
    verdict         TEXT NOT NULL CHECK (verdict IN ('slip', 'no_slip', 'unsure', 'undone')),
    onset_ns        INTEGER,
    offset_ns       INTEGER,
    legs            TEXT NOT NULL DEFAULT '[]',     -- JSON list of fl fr hl hr
    comment         TEXT NOT NULL DEFAULT '',
    annotator       TEXT NOT NULL,
    role            TEXT NOT NULL DEFAULT 'annotator',  -- annotator | lead (adjudication) | import
    client_ms       INTEGER,                        -- time spent as the client measured it
    server_ms       INTEGER,                        -- from lease to submit, as the server saw it
    undoes          INTEGER REFERENCES label_events(id),
    idempotency_key TEXT UNIQUE,
    created_at      TEXT NOT NULL
);
CREATE INDEX label_events_run ON label_events(run_id, start_ns);
CREATE INDEX label_events_annotator ON label_events(annotator, created_at);

-- The current label of each (annotator, run, range): its newest event that no undo has taken back.
CREATE VIEW current_labels AS
SELECT e.* FROM label_events e
WHERE e.verdict != 'undone'
  AND NOT EXISTS (SELECT 1 FROM label_events u WHERE u.undoes = e.id)
  AND e.id = (SELECT MAX(e2.id) FROM label_events e2
              WHERE e2.annotator = e.annotator AND e2.run_id = e.run_id
                AND e2.start_ns = e.start_ns AND e2.end_ns = e.end_ns
                AND e2.verdict != 'undone'
                AND NOT EXISTS (SELECT 1 FROM label_events u2 WHERE u2.undoes = e2.id));
