-- _label_sets: building blocks the queries share; connect() creates them.
--
-- label_bits (view, over _label_rank.sql's label_rank): every label of the vocabulary with its bit, its rank in
--   label_order (0 first); at most 127 labels, so a set fits a HUGEINT mask.
-- label_set_counts(min_labels, passed_only, policy) (table macro): one row per distinct
--   label set among the counted responses, as a bitmask over label_bits, with
--   how many responses gave it (`mask`, `responses`). Counted: responses the
--   quality policy keeps (_quality.sql's judged_responses; all of them when
--   passed_only is false) whose
--   set has at least min_labels labels of the vocabulary; labels outside it
--   are ignored.
-- label_pair_counts(min_labels, passed_only, policy) (table macro): for every ordered
--   pair (a, b) of labels, n_ab = how many of those responses list both (the
--   diagonal: how many list a), with a_bit and b_bit for ordering.
--
-- How: one GROUP BY over responses.valid_labels (each response's label set,
-- the same set as its response_labels rows) gives the few distinct sets (at
-- most 2^labels, in practice hundreds); only those are unnested and turned
-- into masks. A pair (a, b) is then the sum over the masks holding both bits.
-- The plain self-join of response_labels gives the same numbers (the tests
-- check it against a reference) several times slower.
CREATE VIEW label_bits AS
SELECT
    label_id,
    CASE
        WHEN count(*) OVER () > 127 THEN error('the pair queries handle at most 127 labels')
        ELSE rank
    END AS bit
FROM label_rank;

CREATE MACRO label_set_counts(min_labels, passed_only, policy) AS TABLE
WITH label_sets AS (
    SELECT valid_labels, count(*) AS responses
    FROM judged_responses(policy)
    WHERE passes OR NOT passed_only
    GROUP BY valid_labels
),
set_labels AS (
    SELECT valid_labels, responses, unnest(valid_labels) AS label FROM label_sets
),
masks AS (
    SELECT sl.valid_labels, any_value(sl.responses) AS responses,
        bit_or(1::HUGEINT << lb.bit) AS mask
    FROM set_labels AS sl
    JOIN label_bits AS lb ON lb.label_id = sl.label
    GROUP BY sl.valid_labels
)
SELECT mask, sum(responses)::BIGINT AS responses
FROM masks
WHERE bit_count(mask) >= min_labels
GROUP BY mask;

CREATE MACRO label_pair_counts(min_labels, passed_only, policy) AS TABLE
SELECT
    a.label_id AS a,
    b.label_id AS b,
    a.bit AS a_bit,
    b.bit AS b_bit,
    coalesce(sum(mc.responses), 0)::BIGINT AS n_ab
FROM label_bits AS a
CROSS JOIN label_bits AS b
LEFT JOIN label_set_counts(min_labels, passed_only, policy) AS mc
    ON (mc.mask >> a.bit) & 1 = 1 AND (mc.mask >> b.bit) & 1 = 1
GROUP BY a.label_id, b.label_id, a.bit, b.bit;
