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
-- @param passed_only BOOLEAN = true : only responses the quality policy keeps
-- @param quality_policy VARCHAR = 'paper' : which answers pass: paper (Sec. IV-C) or strict (_quality.sql)
-- @matrix value
--
-- How: as `cooccurrence` (label_pair_counts() of queries/_label_sets.sql), then
-- one division.
WITH pairs AS (
    SELECT a, b, a_bit, b_bit, n_ab FROM label_pair_counts($min_labels, $passed_only, $quality_policy)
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
