-- Issue 18 (security): idempotency keys are scoped per user (stored as "<user>\x1f<key>", so the
-- column's UNIQUE holds per user), and a job records who asked for it (NULL: the system,
-- e.g. the demo or a retraining after enough labels).
UPDATE label_events SET idempotency_key = annotator || char(31) || idempotency_key
 WHERE idempotency_key IS NOT NULL AND instr(idempotency_key, char(31)) = 0;
ALTER TABLE jobs ADD COLUMN created_by TEXT;
-- API tokens get an optional expiry (unix seconds) and a scope: read (GET and websockets),
-- annotate (also labels, the queue and replays), full (all the user's role allows).
ALTER TABLE api_tokens ADD COLUMN expires_at REAL;
ALTER TABLE api_tokens ADD COLUMN scope TEXT NOT NULL DEFAULT 'full';
