-- Issue 28: the stance detector's score is now the contact point's ground speed in m/s (it was
-- a robustly scaled sum without a unit). Thresholds chosen by recall before this are in the
-- old unit: void them (the site falls back to PREPARE_SLIP_CUE_MPS until its audits choose a
-- speed) and queue detection again for every run whose active detection is the stance one.
INSERT INTO operating_points (site, detector, threshold, target_recall, recall, recall_lower,
                              slips, audited_slips, effective_n, why, runs_redetected,
                              created_at)
SELECT site, detector, NULL, target_recall, NULL, NULL, slips, audited_slips, effective_n,
       'voided by migration 12: the stance score is now a speed in m/s, so the threshold '
       || 'chosen before (' || threshold || ', in the old unit) no longer applies; the default '
       || 'speed is used until the audits choose one',
       0, strftime('%Y-%m-%dT%H:%M:%f+00:00', 'now')
FROM operating_points o
WHERE detector = 'stance' AND threshold IS NOT NULL
  AND id = (SELECT MAX(id) FROM operating_points p WHERE p.site = o.site);

INSERT INTO jobs (kind, status, params, stage, created_at)
SELECT 'detect', 'queued', json_object('run_id', run_id),
       'queued by migration 12: the stance score is now a speed in m/s',
       strftime('%Y-%m-%dT%H:%M:%f+00:00', 'now')
FROM detections WHERE active = 1 AND detector = 'stance';
