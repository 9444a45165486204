-- training_set: one row per response joined to its episode, what models/ trains from.
--
-- Columns: response_id, episode_id, object_id, participant_id, source; the 6
-- action fields (a_x0 ... a_zf, metres, object-centred), action_type and
-- action_params (the type's parameter vector), and the 7 effect fields
-- (e_dx ... e_qw); label_<id>: 0/1 per valid label of the lake's
-- vocabulary, in label_order (the columns come from the `valid_label` ENUM
-- the lake connection declares), n_labels (how many are 1); canonical_label;
-- the participant's robot_familiarity, sex, english_first.
-- Responses without an episode in the lake (e.g. in_the_wild answers) are
-- left out. Ordered by response_id.
--
-- @param passed_only BOOLEAN = true : only responses the quality policy keeps
-- @param quality_policy VARCHAR = 'paper' : which answers pass: paper (Sec. IV-C) or strict (_quality.sql)
-- @param source VARCHAR = 'any' : only responses of this source ('any' = every source)
-- @param min_labels INTEGER = 0 : only responses with at least this many valid labels
-- @param action_type VARCHAR = 'any' : only episodes of this action type ('any' = every type)
--
-- How: the label columns are worked out once per distinct label set
-- (responses.valid_labels, the same set as the response's response_labels
-- rows) and joined to its responses: the set folds into a bitmask (bit i = the
-- label's rank in label_order, the valid_label ENUM's code: label_bits of
-- queries/_label_sets.sql; labels outside the vocabulary cast to NULL and drop
-- out), label_<id> is bit i of it, with i read from a one-row pivot of the
-- vocabulary. Rows are sorted while they are narrow: `ranked` numbers the
-- responses by response_id (k, a window over responses and their label
-- columns), episodes and participants are joined to it, and the result is
-- ordered by k, the same order as by response_id (ids are unique) with an
-- integer key. The filters sit after the window (so it numbers every response;
-- any k in response_id order would do), which leaves the episodes as the hash
-- join's build side: its probe side keeps `ranked`'s order, so the last sort
-- gets rows almost in order (DuckDB's sort is far cheaper then); the ORDER BY
-- is what guarantees the order, not the join.
-- At 3M responses (bench_scale.py's lake, 2 shared cores, load 5-9, one
-- invocation): 23.3 s vs 30.5 s before (the mask per row, ordered by
-- response_id at the end), the floor 6.5 s (3.6x vs 4.7x); bench_scale.py
-- itself (load 6): 23.1 s, 3.66x the floor, 3.48x its wide floor. The build
-- side is DuckDB's choice from its estimates (moving the label join after the
-- window flipped it): where it picks the other side the rows are still
-- ordered, only slower. Where the old
-- time went (CPU-s, load 7-9): the floor's join 6.0; the participants +1.2,
-- action_type/params +0.6, the label columns per row +4.5, ORDER BY of the
-- wide rows +8-13 (sorting the joined rows moves ~330 bytes a row at random).
WITH bits AS (
    -- one row, one column <label>_bit per label, holding the label's bit
    PIVOT (SELECT label_id, bit FROM label_bits) ON label_id IN valid_label USING first(bit) AS bit
),
label_sets AS (
    -- the few distinct label sets (about a thousand at 3M responses), each with its columns
    SELECT valid_labels,
        ((mask >> COLUMNS('^(.*)_bit$')) & 1)::TINYINT AS 'label_\1',
        bit_count(mask)::INTEGER AS n_labels
    FROM (
        SELECT valid_labels, coalesce(list_aggregate(list_transform(valid_labels,
            l -> 1::HUGEINT << enum_code(TRY_CAST(l AS valid_label))), 'bit_or'), 0) AS mask
        FROM (SELECT DISTINCT valid_labels FROM responses)
    )
    CROSS JOIN bits
),
ranked AS (
    -- k: the response's rank by response_id, sorted here while the rows are narrow
    SELECT row_number() OVER (ORDER BY r.response_id) AS k,
        r.response_id, r.episode_id, r.participant_id, r.source, r.canonical_label,
        r.passes, s.* EXCLUDE (valid_labels)
    FROM judged_responses($quality_policy) AS r
    JOIN label_sets AS s ON s.valid_labels IS NOT DISTINCT FROM r.valid_labels
)
SELECT
    i.response_id, i.episode_id, e.object_id, i.participant_id, i.source,
    e.a_x0, e.a_y0, e.a_z0, e.a_xf, e.a_yf, e.a_zf, e.action_type, e.action_params,
    e.e_dx, e.e_dy, e.e_dz, e.e_qx, e.e_qy, e.e_qz, e.e_qw,
    COLUMNS('^label_'), i.n_labels,  -- label_<id>: from label_sets (no other table has them)
    i.canonical_label,
    p.robot_familiarity, p.sex, p.english_first
FROM ranked AS i
LEFT JOIN episodes AS e ON e.episode_id = i.episode_id
LEFT JOIN participants AS p ON p.participant_id = i.participant_id
WHERE e.episode_id IS NOT NULL
  AND ($action_type = 'any' OR e.action_type = $action_type)
  AND (i.passes OR NOT $passed_only)
  AND ($source = 'any' OR i.source = $source)
  AND i.n_labels >= $min_labels
ORDER BY i.k
