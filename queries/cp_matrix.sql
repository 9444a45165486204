-- cp_matrix: conditional probability CP(a, b) = P(a | b) between valid labels (Fig. 7).
--
-- Convention (which argument is conditioned on): the SECOND one.
--     CP(a, b) = P(a | b) = count(responses with a and b) / count(responses with b)
-- so the row (a = touch, b = knock, value = 0.93) reads "93% of the responses
-- that list knock also list touch", the paper's Fig. 7 example. (Eq. 5 prints
-- the denominator as a count of "l_b in L'", which is always true; the text
-- and the figure make clear it counts responses that contain b.)
-- One row per ordered pair of the lake's labels, in label_order; the diagonal
-- is 1; value is NULL where b was used by nobody (P(a | b) is undefined).
-- n_ab and n_b are the counts behind value. Same responses as `cooccurrence`.
--
-- @param min_labels INTEGER = 2 : only responses with at least this many valid labels
-- @param passed_only BOOLEAN = true : only responses that passed the quality checks
-- @matrix value
--
-- How: as `cooccurrence` (one GROUP BY of the label sets, as bitmasks, then
-- pair counts from the few distinct masks), then one division.
WITH vocab AS (
    SELECT
        label_id,
        CASE
            WHEN count(*) OVER () > 127 THEN error('cp_matrix: more than 127 labels')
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
),
pairs AS (
    SELECT
        a.label_id AS a,
        b.label_id AS b,
        a.bit AS a_bit,
        b.bit AS b_bit,
        coalesce(sum(mc.responses), 0)::BIGINT AS n_ab
    FROM vocab AS a
    CROSS JOIN vocab AS b
    LEFT JOIN mask_counts AS mc
        ON (mc.mask >> a.bit) & 1 = 1 AND (mc.mask >> b.bit) & 1 = 1
    GROUP BY a.label_id, b.label_id, a.bit, b.bit
)
SELECT
    p.a,
    p.b,
    CASE
        WHEN p.a = p.b THEN 1.0
        WHEN d.n_ab = 0 THEN NULL
        ELSE p.n_ab / d.n_ab
    END::DOUBLE AS value,
    p.n_ab,
    d.n_ab AS n_b
FROM pairs AS p
JOIN pairs AS d ON d.a = p.b AND d.b = p.b
ORDER BY p.a_bit, p.b_bit
