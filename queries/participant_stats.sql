-- participant_stats: who answered, as the paper's Table II.
--
-- One row per (metric, value): metric 'total' (value 'all'), 'sex',
-- 'robot_familiarity' (their values in the order of schemas/demographics.py,
-- bound as $sex_values and $robot_familiarity_values) and 'english_first'
-- (yes | no); 'unknown' where the participant left it empty.
-- responses / participants = how many responses / distinct participants have
-- that value; the _pct columns are percentages of all included responses /
-- participants, rounded to 0.1. Table II's percentages are of responses
-- (e.g. "None: 80.3% (360)" of 448), so compare with responses_pct.
-- Only participants with at least one included response count.
--
-- @param passed_only BOOLEAN = true : only responses the quality policy keeps
-- @param quality_policy VARCHAR = 'paper' : which answers pass: paper (Sec. IV-C) or strict (_quality.sql)
WITH included AS (
    SELECT r.response_id, r.participant_id,
           coalesce(p.sex, 'unknown') AS sex,
           coalesce(p.robot_familiarity, 'unknown') AS robot_familiarity,
           CASE p.english_first WHEN true THEN 'yes' WHEN false THEN 'no' ELSE 'unknown' END
               AS english_first
    FROM judged_responses($quality_policy) AS r
    LEFT JOIN participants AS p ON p.participant_id = r.participant_id
    WHERE r.passes OR NOT $passed_only
),
facts AS (
    SELECT 1 AS metric_ord, 'total' AS metric, 'all' AS value, 0 AS value_ord, response_id, participant_id
    FROM included
    UNION ALL
    SELECT 2, 'sex', sex,
           coalesce(list_position($sex_values, sex), len($sex_values) + 1),
           response_id, participant_id
    FROM included
    UNION ALL
    SELECT 3, 'robot_familiarity', robot_familiarity,
           coalesce(list_position($robot_familiarity_values, robot_familiarity),
                    len($robot_familiarity_values) + 1),
           response_id, participant_id
    FROM included
    UNION ALL
    SELECT 4, 'english_first', english_first,
           CASE english_first WHEN 'yes' THEN 0 WHEN 'no' THEN 1 ELSE 2 END,
           response_id, participant_id
    FROM included
),
totals AS (
    SELECT count(*) AS responses, count(DISTINCT participant_id) AS participants FROM included
)
SELECT
    f.metric,
    f.value,
    count(*)::BIGINT AS responses,
    round(100.0 * count(*) / t.responses, 1)::DOUBLE AS responses_pct,
    count(DISTINCT f.participant_id)::BIGINT AS participants,
    round(100.0 * count(DISTINCT f.participant_id) / t.participants, 1)::DOUBLE AS participants_pct
FROM facts AS f
CROSS JOIN totals AS t
GROUP BY f.metric_ord, f.metric, f.value, f.value_ord, t.responses, t.participants
ORDER BY f.metric_ord, f.value_ord, f.value
