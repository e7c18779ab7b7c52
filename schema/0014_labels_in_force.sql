-- Issue 30 item 6: which label event is in force for its (annotator, run, range) is kept in a
-- table of its own, set by triggers, instead of worked out per label by the current_labels
-- view on every read. With 800,000 labels the queue's claim checked every free item through
-- that view's newest-event and undo lookups, about 220 labels an item, and took seconds.
-- The rule is the view's: the newest event of the key that is not an undo and that no undo
-- has taken back (so undoing the newest puts the one before it back in force).
CREATE TABLE labels_in_force (
    event_id  INTEGER PRIMARY KEY,
    run_id    INTEGER NOT NULL,
    start_ns  INTEGER NOT NULL,
    end_ns    INTEGER NOT NULL,
    annotator TEXT NOT NULL,
    role      TEXT NOT NULL
);
INSERT INTO labels_in_force SELECT id, run_id, start_ns, end_ns, annotator, role FROM current_labels;
CREATE INDEX labels_in_force_range ON labels_in_force(run_id, start_ns, end_ns, annotator);
DROP VIEW current_labels;
CREATE VIEW current_labels AS
SELECT e.* FROM label_events e JOIN labels_in_force f ON f.event_id = e.id;

-- an event (an undo carries the key of the event it undoes) settles its key: the key's events
-- leave the table and the newest one left in force comes back. Equalities on the key, so each
-- statement is a lookup in label_events_range, not a scan.
CREATE TRIGGER labels_in_force_insert AFTER INSERT ON label_events
BEGIN
    DELETE FROM labels_in_force
    WHERE run_id = NEW.run_id AND start_ns = NEW.start_ns AND end_ns = NEW.end_ns
      AND annotator = NEW.annotator;
    INSERT INTO labels_in_force
    SELECT e.id, e.run_id, e.start_ns, e.end_ns, e.annotator, e.role FROM label_events e
    WHERE e.run_id = NEW.run_id AND e.start_ns = NEW.start_ns AND e.end_ns = NEW.end_ns
      AND e.annotator = NEW.annotator AND e.verdict != 'undone'
      AND NOT EXISTS (SELECT 1 FROM label_events x WHERE x.undoes = e.id)
    ORDER BY e.id DESC LIMIT 1;
END;

-- label events are appended, never changed; a deleted one (tests, a hand repair) hands its key
-- back to the newest that is left
CREATE TRIGGER labels_in_force_delete AFTER DELETE ON label_events
BEGIN
    DELETE FROM labels_in_force
    WHERE run_id = OLD.run_id AND start_ns = OLD.start_ns AND end_ns = OLD.end_ns
      AND annotator = OLD.annotator;
    INSERT INTO labels_in_force
    SELECT e.id, e.run_id, e.start_ns, e.end_ns, e.annotator, e.role FROM label_events e
    WHERE e.run_id = OLD.run_id AND e.start_ns = OLD.start_ns AND e.end_ns = OLD.end_ns
      AND e.annotator = OLD.annotator AND e.verdict != 'undone'
      AND NOT EXISTS (SELECT 1 FROM label_events x WHERE x.undoes = e.id)
    ORDER BY e.id DESC LIMIT 1;
END;
