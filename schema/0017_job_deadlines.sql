-- Issue 43 item 1: a wall-time limit per job. A worker alive but stuck never recovers its own
-- job, so the supervisor kills the worker of a job past its deadline (prepare.jobs._limits).
ALTER TABLE jobs ADD COLUMN time_limit_s REAL;  -- seconds, the kind's limit for its input
ALTER TABLE jobs ADD COLUMN deadline_at REAL;   -- unix seconds; NULL while queued
