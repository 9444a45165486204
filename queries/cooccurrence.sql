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
-- @param passed_only BOOLEAN = true : only responses the quality policy keeps
-- @param quality_policy VARCHAR = 'paper' : which answers pass: paper (Sec. IV-C) or strict (_quality.sql)
-- @matrix value
--
-- How: label_pair_counts() (queries/_label_sets.sql, created by connect())
-- groups the few distinct label sets of the counted responses as bitmasks and
-- sums, for a pair (a, b), the sets holding both bits.
SELECT a, b, n_ab AS value
FROM label_pair_counts($min_labels, $passed_only, $quality_policy)
ORDER BY a_bit, b_bit
