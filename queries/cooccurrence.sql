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
-- How: label_bits and label_set_counts() (queries/_label_sets.sql, created by
-- connect()) give the few distinct label sets of the counted responses as
-- bitmasks with their counts; a pair (a, b) sums the sets holding both bits.
WITH mask_counts AS (
    SELECT mask, responses FROM label_set_counts($min_labels, $passed_only)
)
SELECT
    a.label_id AS a,
    b.label_id AS b,
    coalesce(sum(mc.responses), 0)::BIGINT AS value
FROM label_bits AS a
CROSS JOIN label_bits AS b
LEFT JOIN mask_counts AS mc
    ON (mc.mask >> a.bit) & 1 = 1 AND (mc.mask >> b.bit) & 1 = 1
GROUP BY a.label_id, b.label_id, a.bit, b.bit
ORDER BY a.bit, b.bit
