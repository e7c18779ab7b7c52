-- Issue 41 item 5: the review budget (PREPARE_MIN_EFFORT_REDUCTION). A detection's candidates
-- past the budget wait here as its second tier, out of the queue, until a lead releases them
-- (prepare.detect._budget): then they become anomaly items and leave this table.
CREATE TABLE held_items (
    id           INTEGER PRIMARY KEY,
    detection_id INTEGER NOT NULL REFERENCES detections(id),
    run_id       INTEGER NOT NULL REFERENCES runs(id),
    start_ns     INTEGER NOT NULL,
    end_ns       INTEGER NOT NULL,              -- half-open, as items
    score        REAL NOT NULL
);
CREATE INDEX held_items_detection ON held_items(detection_id);
