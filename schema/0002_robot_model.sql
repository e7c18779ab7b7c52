-- Which Spot model replay and kinematics use for a run: "menagerie" or "fallback".
ALTER TABLE runs ADD COLUMN robot_model TEXT NOT NULL DEFAULT 'fallback';
