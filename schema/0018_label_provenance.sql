-- Issue 43 item 10: an imported label keeps the role `import` (which decides what is served
-- and what is final); what the export it came from said of it (its role, when it was made)
-- is kept beside it, as JSON, outside the digest that makes a second import add nothing.
ALTER TABLE label_events ADD COLUMN provenance TEXT;  -- JSON {"role", "created_at"}, or NULL
