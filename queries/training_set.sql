-- training_set: one row per response joined to its episode, what models/ trains from.
--
-- Columns: response_id, episode_id, object_id, participant_id, source; the 6
-- action fields (a_x0 ... a_zf, metres, object-centred) and the 7 effect
-- fields (e_dx ... e_qw); label_<id>: 0/1 per valid label of the lake's
-- vocabulary, in label_order (the columns come from the `valid_label` ENUM
-- the lake connection declares), n_labels (how many are 1); canonical_label;
-- the participant's robot_familiarity, sex, english_first.
-- Responses without an episode in the lake (e.g. in_the_wild answers) are
-- left out. Ordered by response_id.
--
-- @param passed_only BOOLEAN = true : only responses that passed the quality checks
-- @param source VARCHAR = 'any' : only responses of this source ('any' = every source)
-- @param min_labels INTEGER = 0 : only responses with at least this many valid labels
--
-- How: one GROUP BY folds each response's labels into a bitmask (bit i = the
-- label's rank in label_order: label_bits of queries/_label_sets.sql); label_<id> is bit i of it, with i read from a
-- one-row pivot of the vocabulary (so no per-label aggregate over 2 rows per
-- response).
WITH bits AS (
    -- one row, one column <label>_bit per label, holding the label's bit
    PIVOT (SELECT label_id, bit FROM label_bits) ON label_id IN valid_label USING first(bit) AS bit
),
included AS (
    SELECT response_id, episode_id, participant_id, source, canonical_label
    FROM responses
    WHERE (passed_quality_checks OR NOT $passed_only)
      AND ($source = 'any' OR source = $source)
),
masks AS (
    SELECT rl.response_id, bit_or(1::HUGEINT << v.bit) AS mask
    FROM response_labels AS rl
    JOIN label_bits AS v ON v.label_id = rl.label
    GROUP BY rl.response_id
)
SELECT
    i.response_id, i.episode_id, e.object_id, i.participant_id, i.source,
    e.a_x0, e.a_y0, e.a_z0, e.a_xf, e.a_yf, e.a_zf,
    e.e_dx, e.e_dy, e.e_dz, e.e_qx, e.e_qy, e.e_qz, e.e_qw,
    ((coalesce(m.mask, 0) >> COLUMNS('^(.*)_bit$')) & 1)::TINYINT AS 'label_\1',
    bit_count(coalesce(m.mask, 0))::INTEGER AS n_labels,
    i.canonical_label,
    p.robot_familiarity, p.sex, p.english_first
FROM included AS i
JOIN episodes AS e ON e.episode_id = i.episode_id
LEFT JOIN masks AS m ON m.response_id = i.response_id
LEFT JOIN participants AS p ON p.participant_id = i.participant_id
CROSS JOIN bits
WHERE bit_count(coalesce(m.mask, 0)) >= $min_labels
ORDER BY i.response_id
