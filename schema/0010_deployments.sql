-- Deployment replays get a table of their own (issue 19): they were kept only as the result
-- JSON of their 'deploy' jobs and queried with json_extract from a route. The replays stored
-- so far are copied over, oldest first; the jobs keep their results too.
CREATE TABLE deployments (
    id          INTEGER PRIMARY KEY,
    run_id      INTEGER NOT NULL REFERENCES runs(id),
    model       TEXT NOT NULL,               -- the model version replayed, e.g. 'v0003'
    job_id      INTEGER REFERENCES jobs(id), -- the job that made it (NULL: made outside one)
    result      TEXT NOT NULL,               -- JSON: prepare.predict.deployment()'s record
    created_at  TEXT NOT NULL
);
CREATE INDEX deployments_run ON deployments(run_id, id);
INSERT INTO deployments (run_id, model, job_id, result, created_at)
SELECT json_extract(params, '$.run_id'),
       COALESCE(json_extract(result, '$.model'), json_extract(params, '$.model'), ''),
       id, result, COALESCE(finished_at, created_at)
  FROM jobs
 WHERE kind = 'deploy' AND status = 'done' AND result IS NOT NULL
   AND json_extract(params, '$.run_id') IN (SELECT id FROM runs)
 ORDER BY id;
