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
-- How: one GROUP BY over response_labels folds each response's labels into a
-- bitmask (bit i = the label's rank in label_order; up to 127 labels). Responses
-- share few distinct masks (at most 2^labels, in practice hundreds), so the
-- pairs are counted from (mask, responses) rows instead of a self-join of
-- response_labels.
WITH vocab AS (
    SELECT
        label_id,
        CASE
            WHEN count(*) OVER () > 127 THEN error('cooccurrence: more than 127 labels')
            ELSE (row_number() OVER (ORDER BY label_order, label_id) - 1)::INTEGER
        END AS bit
    FROM labels
),
masks AS (
    SELECT rl.response_id, bit_or(1::HUGEINT << v.bit) AS mask
    FROM response_labels AS rl
    JOIN vocab AS v ON v.label_id = rl.label
    GROUP BY rl.response_id
    HAVING bit_count(mask) >= $min_labels
),
mask_counts AS (
    SELECT m.mask, count(*) AS responses
    FROM masks AS m
    -- drop the responses marked failed: a small build side, unlike a semi join
    -- with the (many) passed ones; response_labels rows belong to responses
    -- (ingest commits both together)
    ANTI JOIN responses AS r
        ON r.response_id = m.response_id AND NOT r.passed_quality_checks AND $passed_only
    GROUP BY m.mask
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
