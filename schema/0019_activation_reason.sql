-- Issue 44 item 4: only a usable version becomes active by itself; a lead who activates one
-- that is not usable says why, and the reason is kept with the version.
ALTER TABLE models ADD COLUMN activation_reason TEXT;  -- a lead's words, or NULL
