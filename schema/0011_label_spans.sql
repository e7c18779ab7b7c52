-- Slip spans: a slip label holds every slip of its item, each with its onset, offset and
-- legs. label_events keeps onset_ns / offset_ns / legs as the extent of its spans (the first
-- onset, the last offset, the legs of any span), for readers of one range per label.
CREATE TABLE label_spans (
    id          INTEGER PRIMARY KEY,
    event_id    INTEGER NOT NULL REFERENCES label_events(id) ON DELETE CASCADE,
    onset_ns    INTEGER NOT NULL,
    offset_ns   INTEGER NOT NULL,
    legs        TEXT NOT NULL DEFAULT '[]',     -- JSON list of fl fr hl hr
    CHECK (offset_ns > onset_ns)
);
CREATE INDEX label_spans_event ON label_spans(event_id, onset_ns);

-- an old slip label becomes one span: its onset and offset, or its range where it had none
INSERT INTO label_spans (event_id, onset_ns, offset_ns, legs)
SELECT id, COALESCE(onset_ns, start_ns), COALESCE(offset_ns, end_ns), legs
FROM label_events
WHERE verdict = 'slip' AND COALESCE(offset_ns, end_ns) > COALESCE(onset_ns, start_ns);
