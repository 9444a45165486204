-- hierarchy: the label hierarchy at threshold t, as edges (Sec. III-E, Fig. 8).
--
-- With CP(a, b) = P(a | b) (see cp_matrix), for each pair of different labels:
--     a ≡ b            when CP(a, b) > t and CP(b, a) > t   -> relation 'equivalent'
--     b = child(a)     when CP(a, b) > t and CP(b, a) <= t  -> relation 'parent_of'
--     unrelated        otherwise                             -> relation 'none'
-- 'parent_of' rows read "a is the parent (the more general label) of b": most
-- responses listing b also list a (tip -> touch: touch is tip's parent). An
-- 'equivalent' or 'none' pair appears once, a before b in label_order. A CP
-- that is undefined (a label nobody used) counts as 0. cp_ab = CP(a, b),
-- cp_ba = CP(b, a). Same responses as `cooccurrence`.
--
-- @param t DOUBLE = 0.5 : the CP threshold t in [0, 1]
-- @param all_pairs BOOLEAN = false : also list unrelated pairs (relation 'none')
-- @param min_labels INTEGER = 2 : only responses with at least this many valid labels
-- @param passed_only BOOLEAN = true : only responses the quality policy keeps
-- @param quality_policy VARCHAR = 'paper' : which answers pass: paper (Sec. IV-C) or strict (_quality.sql)
--
-- How: CP as in `cp_matrix` (label_pair_counts() of queries/_label_sets.sql).
WITH pairs AS (
    SELECT a, b, a_bit, b_bit, n_ab FROM label_pair_counts($min_labels, $passed_only, $quality_policy)
),
cp AS (
    -- cp = CP(a, b) = P(a | b); 0 where b was used by nobody.
    SELECT p.a, p.b, p.a_bit, p.b_bit,
           CASE WHEN d.n_ab = 0 THEN 0.0 ELSE p.n_ab / d.n_ab END::DOUBLE AS cp
    FROM pairs AS p
    JOIN pairs AS d ON d.a = p.b AND d.b = p.b
    WHERE p.a <> p.b
),
relations AS (
    SELECT
        x.a, x.b, x.a_bit, x.b_bit,
        x.cp AS cp_ab,
        y.cp AS cp_ba,
        -- NULL where only CP(b, a) > t: that pair is listed as (b, a) 'parent_of'.
        CASE
            WHEN x.cp > $t AND y.cp > $t THEN 'equivalent'
            WHEN x.cp > $t THEN 'parent_of'
            WHEN y.cp <= $t THEN 'none'
        END AS relation
    FROM cp AS x
    JOIN cp AS y ON y.a = x.b AND y.b = x.a
)
SELECT a, b, relation, cp_ab, cp_ba
FROM relations
WHERE relation = 'parent_of'
   OR (relation = 'equivalent' AND a_bit < b_bit)
   OR (relation = 'none' AND a_bit < b_bit AND $all_pairs)
ORDER BY CASE relation WHEN 'equivalent' THEN 0 WHEN 'parent_of' THEN 1 ELSE 2 END, a_bit, b_bit
