-- cooccurrence: how many responses list both labels a and b (the paper's Fig. 6).
--
-- One row per ordered pair (a, b) of the lake's valid labels (every label of
-- the `labels` table, so labels nobody used appear with 0), in label_order.
-- value = the number of responses whose valid labels include both a and b;
-- the diagonal (a, a) is the number of responses listing a. Symmetric.
-- Counted over responses with at least $min_labels valid labels: the paper
-- drops single-label responses before analysing co-occurrence (Sec. V-B).
--
-- @param min_labels INTEGER = 2 : only responses with at least this many valid labels
-- @param passed_only BOOLEAN = true : only responses that passed the quality checks
-- @matrix value
--
-- How: one GROUP BY over responses.valid_labels (each response's label set,
-- the same set as its response_labels rows) gives the few distinct label sets
-- (at most 2^labels, in practice hundreds) with their counts; each set becomes
-- a bitmask (bit i = the label's rank in label_order; up to 127 labels) and
-- the pairs are counted from (mask, responses) rows. The plain self-join of
-- response_labels gives the same numbers (tests check it) 3-10x slower.
WITH vocab AS (
    SELECT
        label_id,
        CASE
            WHEN count(*) OVER () > 127 THEN error('cooccurrence: more than 127 labels')
            ELSE (row_number() OVER (ORDER BY label_order, label_id) - 1)::INTEGER
        END AS bit
    FROM labels
),
label_sets AS (
    -- one pass over responses: the label sets of the counted responses, few distinct
    SELECT valid_labels, count(*) AS responses
    FROM responses
    WHERE passed_quality_checks OR NOT $passed_only
    GROUP BY valid_labels
),
set_labels AS (
    SELECT valid_labels, responses, unnest(valid_labels) AS label FROM label_sets
),
mask_counts AS (
    -- each label set as a bitmask of the vocabulary (labels outside it are ignored)
    SELECT mask, sum(responses)::BIGINT AS responses
    FROM (
        SELECT sl.valid_labels, any_value(sl.responses) AS responses,
            bit_or(1::HUGEINT << v.bit) AS mask
        FROM set_labels AS sl
        JOIN vocab AS v ON v.label_id = sl.label
        GROUP BY sl.valid_labels
    )
    WHERE bit_count(mask) >= $min_labels
    GROUP BY mask
)
SELECT
    a.label_id AS a,
    b.label_id AS b,
    coalesce(sum(mc.responses), 0)::BIGINT AS value
FROM vocab AS a
CROSS JOIN vocab AS b
LEFT JOIN mask_counts AS mc
    ON (mc.mask >> a.bit) & 1 = 1 AND (mc.mask >> b.bit) & 1 = 1
GROUP BY a.label_id, b.label_id, a.bit, b.bit
ORDER BY a.bit, b.bit
