-- Who made each version active, and why a new version stayed a candidate (issue 17: no
-- useless model becomes active by itself).
ALTER TABLE models ADD COLUMN activated_by TEXT;    -- 'auto' | 'lead'; NULL: never active
ALTER TABLE models ADD COLUMN candidate_why TEXT;   -- why it did not become active by itself
-- before this migration the first version became active by itself and a lead made the rest
UPDATE models SET activated_by = CASE WHEN id = (SELECT MIN(id) FROM models) THEN 'auto'
                                      ELSE 'lead' END
 WHERE activated_at IS NOT NULL;
