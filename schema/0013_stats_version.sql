-- Issue 30 item 6: every write to what the stats read moves one counter, so the app can keep
-- the stats it computed with the counter's value and recompute them only when it moved (the
-- stats of 900,000 labels took a minute to compute, on every dashboard request).
CREATE TABLE stats_version (id INTEGER PRIMARY KEY CHECK (id = 1), n INTEGER NOT NULL);
INSERT INTO stats_version VALUES (1, 0);

CREATE TRIGGER stats_runs_insert AFTER INSERT ON runs
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_runs_update AFTER UPDATE ON runs
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_runs_delete AFTER DELETE ON runs
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_detections_insert AFTER INSERT ON detections
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_detections_update AFTER UPDATE ON detections
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_detections_delete AFTER DELETE ON detections
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_items_insert AFTER INSERT ON items
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_items_update AFTER UPDATE ON items
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_items_delete AFTER DELETE ON items
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_label_events_insert AFTER INSERT ON label_events
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_label_events_update AFTER UPDATE ON label_events
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_label_events_delete AFTER DELETE ON label_events
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_label_spans_insert AFTER INSERT ON label_spans
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_label_spans_update AFTER UPDATE ON label_spans
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_label_spans_delete AFTER DELETE ON label_spans
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_operating_points_insert AFTER INSERT ON operating_points
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_operating_points_update AFTER UPDATE ON operating_points
BEGIN UPDATE stats_version SET n = n + 1; END;
CREATE TRIGGER stats_operating_points_delete AFTER DELETE ON operating_points
BEGIN UPDATE stats_version SET n = n + 1; END;
