-- The current_labels view looks up undo events and the newest event of each
-- (run, range, annotator); without these indexes each lookup scanned every label event,
-- and claiming the next item slowed from milliseconds to 0.4 s at 1,500 labels.
CREATE INDEX label_events_undoes ON label_events(undoes);
CREATE INDEX label_events_range ON label_events(run_id, start_ns, end_ns, annotator);
-- The longest label range bounds the queue's overlap search (review/_queue.py): with this
-- index its MAX is one index lookup, not a scan of every label event per claim.
CREATE INDEX label_events_length ON label_events((end_ns - start_ns));
