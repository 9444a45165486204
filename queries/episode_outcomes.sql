-- episode_outcomes: what the episodes did to the objects, per object and overall (dataset fidelity).
--
-- One row per (action_frame, action_type, object_id) and one per
-- (action_frame, action_type) with object_id = 'all' (the last of its type):
--   episodes          episodes in the lake
--   contact_share     share with any robot-object contact
--   moved_share       share whose centroid moved more than $moved_m
--   tipped_share      share whose final tilt (up axis to world +z) is above $tipped_deg
--   answers           included responses with a canonical label on those episodes
--   nothing_share     share of those answers whose canonical label is 'nothing'
--                     (the paper's Table III "most common": 0.33)
--   miss_share        likewise for 'miss'
--   canonical_shares  every canonical label's share of the answers, in label_order,
--                     as a list of {label, share}
-- action_frame is the frame the episodes' actions were drawn in (support |
-- centroid, read from sim_params by action_frame(), schemas/action_frame.py);
-- action_type the primitive (line | poke | sweep | grasp): a grasp's outcomes
-- are not a line's, so each type is counted apart.
-- Shares are NULL where there is nothing to divide by.
--
-- @param moved_m DOUBLE = 0.01 : an episode moved the object when the centroid went farther (m)
-- @param tipped_deg DOUBLE = 45.0 : an episode tipped the object when the final tilt is above this (deg)
-- @param passed_only BOOLEAN = true : only responses the quality policy keeps
-- @param quality_policy VARCHAR = 'paper' : which answers pass: paper (Sec. IV-C) or strict (_quality.sql)
WITH eps AS (
    SELECT episode_id, object_id, action_frame(sim_params) AS action_frame, action_type,
           any_contact::INTEGER AS contact,
           (translation_m > $moved_m)::INTEGER AS moved,
           (final_tilt_deg > $tipped_deg)::INTEGER AS tipped
    FROM episodes
),
episode_stats AS (
    SELECT action_frame, action_type, coalesce(object_id, 'all') AS object_id,
           grouping(object_id) AS is_all,
           count(*) AS episodes, avg(contact) AS contact_share,
           avg(moved) AS moved_share, avg(tipped) AS tipped_share
    FROM eps
    GROUP BY GROUPING SETS ((action_frame, action_type, object_id), (action_frame, action_type))
),
answers AS (
    SELECT e.action_frame, e.action_type, e.object_id, r.canonical_label
    FROM judged_responses($quality_policy) AS r
    JOIN eps AS e ON e.episode_id = r.episode_id
    WHERE r.canonical_label IS NOT NULL AND (r.passes OR NOT $passed_only)
),
label_counts AS (
    SELECT action_frame, action_type, coalesce(object_id, 'all') AS object_id, canonical_label,
           count(*) AS n
    FROM answers
    GROUP BY GROUPING SETS ((action_frame, action_type, object_id, canonical_label),
                            (action_frame, action_type, canonical_label))
),
vocab AS (
    SELECT label_id, rank + 1 AS ord FROM label_rank
),
label_shares AS (
    SELECT c.action_frame, c.action_type, c.object_id, sum(c.n) AS answers,
           sum(c.n) FILTER (WHERE c.canonical_label = 'nothing') AS n_nothing,
           sum(c.n) FILTER (WHERE c.canonical_label = 'miss') AS n_miss,
           list({'label': c.canonical_label, 'n': c.n} ORDER BY coalesce(v.ord, 1e9), c.canonical_label)
               AS counts
    FROM label_counts AS c
    LEFT JOIN vocab AS v ON v.label_id = c.canonical_label
    GROUP BY c.action_frame, c.action_type, c.object_id
)
SELECT
    s.action_frame,
    s.action_type,
    s.object_id,
    s.episodes,
    s.contact_share::DOUBLE AS contact_share,
    s.moved_share::DOUBLE AS moved_share,
    s.tipped_share::DOUBLE AS tipped_share,
    coalesce(l.answers, 0)::BIGINT AS answers,
    (coalesce(l.n_nothing, 0) / l.answers)::DOUBLE AS nothing_share,
    (coalesce(l.n_miss, 0) / l.answers)::DOUBLE AS miss_share,
    [{'label': x.label, 'share': (x.n / l.answers)::DOUBLE} FOR x IN coalesce(l.counts, [])]
        AS canonical_shares
FROM episode_stats AS s
LEFT JOIN label_shares AS l ON l.action_frame = s.action_frame
    AND l.action_type = s.action_type AND l.object_id = s.object_id
ORDER BY s.action_frame, s.action_type, s.is_all, s.object_id
