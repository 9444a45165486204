"""``select-action``: invert the labeling function to choose actions likely to get a label.

Two searches for argmax_a E[P(L | ., e)] (``--search``, ``choose_search``):
``sim`` simulates e in PyBullet with the lake's own parameters and scores it
with P(L | e) (``sim_search.py``); ``model`` predicts it, as follows. ``auto`` takes
``sim`` below ``AUTO_MODEL_FROM`` episodes, where no forward model has enough.

``model``: argmax_a P(clear | a) E[P(L | a, e)] with e ~ forward model(object, a),
searched over the model's action type's box (``search_box``) by the
cross-entropy method. The forward model is learned from every episode of the
lake of that type, in the model's frame (labels not needed); see
``forward.py`` for which model and why. P(clear | a), that the episode can
start at all, is learned by trying the actions' starts in PyBullet
(``clearance.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.models.cem import CEMParams, cem_maximize
from affordlake.models.clearance import fit_clearance
from affordlake.models.features import ACTION_FEATURES, EFFECT_FEATURES, action_columns
from affordlake.models.forward import choose_forward, forward_inputs
from affordlake.models.predict import check_vocabulary, load_model
from affordlake.models.sim_search import DEFAULT_ROLLOUTS, YAWS, simulate_search
from affordlake.models.verify_actions import (
    BASE_RATE_EPISODES,
    base_rates,
    lake_seeds,
    verify_actions,
    verify_seeds,
)
from affordlake.queries.runner import run_sql
from affordlake.schemas.action_frame import SUPPORT, action_frame_of
from affordlake.schemas.action_types import LINE
from affordlake.schemas.primitives import ActionSpace, primitive
from affordlake.sim_logger.actions import low_box
from affordlake.survey.crowd_model import is_round
from affordlake.tables import read_table

TRIALS = 4  # simulated episodes per chosen action under --verify


def _episodes(lake: Lake, model):
    """The lake's episodes of the model's type, frame and tool orientation: no others.

    Another frame's actions are other positions, another orientation's touch
    with another part of the hand, and another primitive's another motion, so neither the forward model nor the search box may use
    them: the search stays within the model's one type. The actions are the
    model's own features, read as ``train`` read them (``action_columns``).
    """

    frame, action_type = model.action_frame, model.action_type
    columns = ", ".join(
        ["object_id", "sim_params", "action_params", *ACTION_FEATURES, *EFFECT_FEATURES]
    )
    table = run_sql(
        lake,
        f"SELECT {columns} FROM episodes WHERE action_frame(sim_params) = $frame"
        " AND tool_orientation(sim_params) = $tool AND action_type = $type",
        {"frame": frame, "tool": model.tool_orientation, "type": action_type},
    )
    if table.num_rows == 0:
        raise AffordlakeError(
            f"{lake.root}: no {action_type} episodes in the {frame} action frame with the tool"
            f" pointing {model.tool_orientation}, as the model was trained (run `affordlake"
            " ingest episodes`, or use the lake the model came from)"
        )
    _, action_cols = action_columns(
        table, action_type, model.action_features, f"{lake.root}: episodes"
    )
    cols = {c: table.column(c).to_pylist() for c in ("object_id", "sim_params", *EFFECT_FEATURES)}
    objects = np.array(cols["object_id"], dtype=object)
    actions = np.column_stack(action_cols)
    effects = np.column_stack([np.asarray(cols[c], float) for c in EFFECT_FEATURES])
    return objects, actions, effects, cols["sim_params"]


def search_box(model, actions: np.ndarray, sim_params: str) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of each of the model's action features: where the search looks.

    A line's: the start and end cubes its episodes were drawn from
    (``action_box``), and the lines' shortest and longest duration where
    that is a feature. Another type's: each parameter's min and max over the
    lake's episodes of the type (``actions``): the volume its draws covered,
    where the forward model has episodes (docs/models.md, "Action selection").
    """
    if model.action_type == LINE:
        low, high = action_box(sim_params)
        extra = actions[:, len(low) :]
        return np.append(low, extra.min(axis=0)), np.append(high, extra.max(axis=0))
    return actions.min(axis=0), actions.max(axis=0)


def action_box(sim_params: str) -> tuple[np.ndarray, np.ndarray]:
    """The start and end cubes the lake's actions were drawn from, as (low, high) of 6.

    In the support frame the cubes are cut at the table clearance, as the
    episodes' re-draws cut them (``sim_logger.episode``).
    """

    params = json.loads(sim_params)
    space = ActionSpace(**{k: tuple(v) for k, v in params["action_space"].items()})
    # support-frame episodes record the clearance (both came with episode schema 3)
    floor = float(params["min_tool_height_m"]) if action_frame_of(params) == SUPPORT else -np.inf
    return low_box(space, floor)


def _is_round(lake: Lake, object_id: str) -> bool:

    for r in read_table(lake, "objects").to_pylist():
        if r["object_id"] == object_id:
            return is_round((r["dim_x_m"], r["dim_y_m"], r["dim_z_m"]))
    return False


SEARCHES = ("auto", "model", "sim")
# ``auto``: the learned forward model from this many episodes of the model's type and
# frame (the 1,800-episode lake's 3.3x median, issue 31); simulation below it (90: 1.0x).
AUTO_MODEL_FROM = 1000


# The classifier that scores each search's effects by default (docs/models.md, "Action
# selection"): ``sim``'s effects are measured, so P(L | e); ``model``'s predicted, P(L | a, e).
SCORED_BY = {"sim": "effects", "model": "combined"}


def choose_search(search: str, episodes: int) -> tuple[str, str]:
    """(the search to run, why): ``auto`` by the lake's size, else as asked."""
    if search not in SEARCHES:
        raise AffordlakeError(f"--search must be one of {', '.join(SEARCHES)}, not {search!r}")
    if search != "auto":
        return search, "asked for"
    if episodes >= AUTO_MODEL_FROM:
        return "model", f"auto: {episodes} episodes >= {AUTO_MODEL_FROM}, a forward model learns"
    return "sim", f"auto: {episodes} episodes < {AUTO_MODEL_FROM}, too few to learn effects from"


def select_action(
    model_dir: Path | str,
    lake_root: Path | str,
    object_id: str,
    label: str,
    n: int = 5,
    seed: int = 0,
    verify: bool = False,
    trials: int | None = None,
    feature_set: str | None = None,
    cem: CEMParams | None = None,
    progress: bool = False,
    search: str = "auto",
    rollouts: int | None = None,
    workers: int = 1,
    ray_address: str | None = None,
    base_episodes: int | None = None,
) -> dict:
    """The top ``n`` actions for ``label`` on ``object_id``; with ``verify``, their success
    (``progress``: bars over the rollouts and the verifying episodes)."""

    if n < 1:
        raise AffordlakeError(f"--n must be >= 1, not {n}")
    if workers < 1:
        raise AffordlakeError(f"--workers must be >= 1, not {workers}")
    lake = Lake.of(lake_root)
    model = load_model(model_dir)
    model.check_label(label)
    check_vocabulary(model, lake.root)
    objects, actions, effects, sim_params = _episodes(lake, model)
    _check_object(objects, object_id, lake, model)
    chosen, why = choose_search(search, len(objects))
    feature_set = SCORED_BY[chosen] if feature_set is None else feature_set
    first = int(np.flatnonzero(objects == object_id)[0])
    low, high = search_box(model, actions, sim_params[first])
    head = {"object_id": object_id, "label": label, "feature_set": feature_set}
    head["search"] = {"chosen": chosen, "asked": search, "why": why}
    if chosen == "sim":
        result = head | _by_simulation(
            lake, model, object_id, label, low, high, sim_params[first], n, seed, feature_set,
            rollouts, workers, ray_address, progress,
            (actions[objects == object_id], effects[objects == object_id]),
        )  # fmt: skip
        excluded = [result["rollouts"]["seed"]]
    else:
        result = head | _by_forward_model(
            lake, model, object_id, label, objects, actions, effects, low, high, n, seed,
            feature_set, cem, sim_params[first],
        )  # fmt: skip
        excluded = []
    if verify:
        top = np.array([a["action"] for a in result["actions"]], float)
        result["verify"] = _verify(
            lake, model, object_id, label, top, trials, seed, progress, excluded,
            sim_params[first], base_episodes,
        )  # fmt: skip
    return result


def _by_simulation(
    lake, model, object_id, label, low, high, sim_params, n, seed, feature_set, rollouts,
    workers, ray_address, progress, known,
) -> dict:  # fmt: skip
    """``--search sim``: rollouts in PyBullet, scored by ``feature_set``'s P(label | .)
    (``sim_search.py``)."""

    found = simulate_search(
        lake, model, object_id, label, low, high, sim_params,
        DEFAULT_ROLLOUTS if rollouts is None else rollouts, seed, feature_set, workers,
        ray_address, progress, known=known,
    )  # fmt: skip
    expected = found.expected()
    top = _distinct_best(found.candidates, expected, n)
    started = sum(len(e) for e in found.effects)
    return _search_space(model, low, high) | {
        "rollouts": {
            "episodes": found.rollouts,
            "started": started,
            "yaws_per_candidate": YAWS,
            "screened": found.screened,
            "screened_from_lake": found.lake_screened,
            "promoted_from_lake": found.from_lake,
            "candidates": len(found.candidates),
            "seed": found.seed,
            "written_to_lake": False,
            "sim_params": "the lake's (episode sim_params of the object)",
        },
        "actions": [
            {
                "action": _rounded(found.candidates[i]),
                "simulated_effect": _rounded(
                    np.mean(found.effects[i], axis=0) if found.effects[i] else np.zeros(7)
                ),
                "probability": round(float(expected[i]), 4),
                "rollout_scores": [round(s, 4) for s in found.scores[i]],
                "p_start_clear": round(len(found.effects[i]) / len(found.scores[i]), 4),
            }
            for i in top
        ],
    }


def _by_forward_model(
    lake, model, object_id, label, objects, actions, effects, low, high, n, seed, feature_set,
    cem, sim_params,
) -> dict:  # fmt: skip
    """``--search model``: CEM over the learned forward model and the start clearance."""
    forward = choose_forward(objects, actions, effects, seed)
    clearance = fit_clearance(
        lake, object_id, low, high, seed, model.action_frame, action_type=model.action_type,
        sim_params=sim_params,
    )  # fmt: skip

    def label_probability(candidates: np.ndarray) -> np.ndarray:
        samples = forward.model.samples(forward_inputs([object_id] * len(candidates), candidates))
        m, k, _ = samples.shape
        flat_a = np.repeat(candidates, k, axis=0)
        p = model.probabilities(flat_a, samples.reshape(m * k, -1), feature_set)[label]
        return p.reshape(m, k).mean(axis=1)

    def objective(candidates: np.ndarray) -> np.ndarray:
        """P(the episode can start) x P(L | a, e): a start inside the object never runs."""
        return clearance.of_actions(candidates) * label_probability(candidates)

    rng = np.random.default_rng([seed, 0x5E1EC7])
    seen, values = cem_maximize(objective, low, high, rng, cem)
    top = seen[_distinct_best(seen, values, n)]
    predicted = forward.model.predict(forward_inputs([object_id] * len(top), top))
    p_label, p_clear = label_probability(top), clearance.of_actions(top)
    return {
        **_search_record(model, low, high, forward, clearance),
        "actions": [
            {
                "action": _rounded(a),
                "predicted_effect": _rounded(e),
                "probability": round(float(pl), 4),
                "p_start_clear": round(float(pc), 4),
            }
            for a, e, pl, pc in zip(top, predicted, p_label, p_clear, strict=True)
        ],
    }


def _check_object(objects: np.ndarray, object_id: str, lake: Lake, model) -> None:
    known = sorted(set(objects.tolist()))
    if object_id not in known:
        raise AffordlakeError(
            f"--object {object_id!r}: no episodes of it in {lake.root} of the model's type"
            f" and frame ({model.action_type}, {model.action_frame}: objects {', '.join(known)})"
        )


def _search_space(model, low, high) -> dict:
    """Where either search looked: the model's frame, type, action features and box."""
    return {
        "action_frame": model.action_frame,
        "action_type": model.action_type,
        "action_features": list(model.action_features),
        "search_box": {"low": _rounded(low), "high": _rounded(high)},
    }


def _search_record(model, low, high, forward, clearance) -> dict:
    """What the search ran in and with: the frame, type, box, forward and clearance models."""
    return _search_space(model, low, high) | {
        "forward_model": {
            "chosen": forward.chosen,
            "held_out_rmse": forward.held_out_rmse,
            "object_mean_rmse": forward.baseline_rmse,
            "episodes": forward.n_episodes,
        },
        "start_clearance": {"tries": len(clearance.clear), "clear_share": clearance.share},
    }


def _rounded(values) -> list[float]:
    return [round(float(v), 4) for v in values]


def _distinct_best(seen: np.ndarray, values: np.ndarray, n: int) -> list[int]:
    """The indices of the ``n`` best actions searched, millimetre duplicates counted once."""
    chosen, keys = [], set()
    for i in np.argsort(-values, kind="stable"):
        key = tuple(np.round(seen[i], 3))
        if key not in keys:
            keys.add(key)
            chosen.append(int(i))
        if len(chosen) == n:
            break
    return chosen


def _verify(
    lake: Lake,
    model,
    object_id: str,
    label: str,
    top,
    trials,
    seed: int,
    progress: bool,
    excluded: list[int],
    sim_params: str,
    base_episodes: int | None = None,
) -> dict:
    """Run the chosen actions in PyBullet and judge them against the base rate of random ones.

    Both sets of episodes get seeds none of the lake's episodes of the object
    and none of the search's rollouts had (``verify_seeds``), run with the
    lake's ``sim_params``, and are judged by the crowd version that labelled
    the lake (``lake_crowd_version``).
    """

    round_object = _is_round(lake, object_id)
    trials = TRIALS if trials is None else trials
    if trials < 1:
        raise AffordlakeError(f"--trials must be >= 1, not {trials}")
    seeds = verify_seeds(lake_seeds(lake, object_id), excluded, seed)
    checked = verify_actions(
        lake, model, object_id, label, top, trials, seed, round_object, progress,
        sim_params, seeds.verify,
    )  # fmt: skip
    base = base_rates(
        lake, model, object_id, label, seed, round_object, sim_params, seeds.base_rate,
        BASE_RATE_EPISODES if base_episodes is None else base_episodes,
    )  # fmt: skip
    checked["base_rate"] = base
    checked["seeds"] = {
        "verify": seeds.verify,
        "base_rate": seeds.base_rate,
        "disjoint_from": list(seeds.avoided),
    }
    for judge, key in (
        ("effect_classifier", "success_effect_classifier"),
        ("crowd", "success_crowd"),
    ):
        rate, b = checked[key], base[judge]
        checked[f"lift_{judge}"] = (rate / b) if rate is not None and b else None
    return checked


def format_selection(result: dict) -> str:
    search = result["search"]
    lines = [f"search: {search['chosen']} ({search['why']})"]
    if search["chosen"] == "sim":
        r = result["rollouts"]
        lines += [
            f"{result['label']} on {result['object_id']}: {r['screened']} actions screened at one"
            f" yaw, {r['candidates']} candidates at {r['yaws_per_candidate']} yaws;"
            f" {r['episodes']} physics-only rollouts (episode"
            f" seed {r['seed']}, the lake's sim_params; {r['started']} started clear; none written"
            " to the lake)",
            f"{'E[P(L)]':>8s} {'started':>8s}  action {_action_heading(result)}  ->  mean"
            " simulated effect dx,dy,dz,qx,qy,qz,qw",
        ]
        effect_key = "simulated_effect"
    else:
        fwd = result["forward_model"]
        lines += [
            f"{result['label']} on {result['object_id']}: forward model {fwd['chosen']}"
            f" (held-out RMSE {', '.join(f'{k} {v:.4f}' for k, v in fwd['held_out_rmse'].items())};"
            f" object mean {fwd['object_mean_rmse']:.4f}; {fwd['episodes']} episodes)",
            f"start clear of the object in {100 * result['start_clearance']['clear_share']:.0f}% of"
            f" {result['start_clearance']['tries']} random starts tried in PyBullet",
            f"{'P(L|a,e)':>8s} {'P(clear)':>8s}  action {_action_heading(result)}  ->  predicted"
            " effect dx,dy,dz,qx,qy,qz,qw",
        ]
        effect_key = "predicted_effect"
    for a in result["actions"]:
        act = ",".join(f"{v:+.3f}" for v in a["action"])
        eff = ",".join(f"{v:+.3f}" for v in a[effect_key])
        lines.append(f"{a['probability']:8.3f} {a['p_start_clear']:8.3f}  {act}  ->  {eff}")
    v = result.get("verify")
    if v:
        base, seeds = v["base_rate"], v["seeds"]
        lines.append(
            f"verified on {v['episodes']} simulated episodes ({v['could_not_start']} could not"
            f" start clear of the object); episode seeds {seeds['verify']} (verified) and"
            f" {seeds['base_rate']} (base rate), disjoint from the lake's and the search's"
            f" ({', '.join(map(str, seeds['disjoint_from']))}):"
        )
        for judge, key, name in (
            ("effect_classifier", "success_effect_classifier", "effect classifier"),
            ("crowd", "success_crowd", f"simulated crowd ({v['crowd_version']}, the lake's)"),
        ):
            rate, b = v[key], base[judge]
            lift = v[f"lift_{judge}"]
            lines.append(
                f"  {name}: {_pct(rate)} got {result['label']}, base rate {_pct(b)} on"
                f" {base['episodes']} fresh random episodes" + (f" ({lift:.1f}x)" if lift else "")
            )
    return "\n".join(lines)


def _action_heading(result: dict) -> str:
    """``line x0,y0,z0,xf,yf,zf (m)``, ``grasp xg,yg,zg,yaw,lift_m (m,m,m,rad,m)``: type, names, units."""
    action_type = result["action_type"]
    names = [n.removeprefix("a_") for n in result["action_features"]]
    units = [primitive(action_type).units[n] for n in names]
    unit = units[0] if len(set(units)) == 1 else ",".join(units)
    return f"{action_type} {','.join(names)} ({unit})"


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.0f}%"
