-- The share with which each item was sampled into the queue: 1 for the detector's items,
-- the audit share for blind audits (earlier audits: the default share of the time, 3%).
-- The recall estimator weighs a confirmed slip by 1 / this share.
ALTER TABLE items ADD COLUMN sample_share REAL;
UPDATE items SET sample_share = CASE kind WHEN 'audit' THEN 0.03 ELSE 1.0 END;

-- Operating points chosen by recall, per site ('' for runs without a site); the newest row
-- of a site is in force. threshold NULL: not enough audited slips yet, or no threshold
-- reaches the target; detection then uses PREPARE_CONTAMINATION.
CREATE TABLE operating_points (
    id              INTEGER PRIMARY KEY,
    site            TEXT NOT NULL,
    detector        TEXT NOT NULL,
    threshold       REAL,
    target_recall   REAL NOT NULL,
    recall          REAL,                   -- estimated at the threshold
    recall_lower    REAL,                   -- Wilson 95% lower bound (effective sample size)
    slips           INTEGER NOT NULL,       -- confirmed slips scored
    audited_slips   INTEGER NOT NULL,       -- of them found in blind audits
    effective_n     REAL NOT NULL,
    why             TEXT NOT NULL,
    runs_redetected INTEGER NOT NULL DEFAULT 0,
    created_at      TEXT NOT NULL
);
CREATE INDEX operating_points_site ON operating_points(site, id);
