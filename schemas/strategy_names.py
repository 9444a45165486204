"""The names and defaults of ``survey next``'s strategies (no numpy: the CLI's parser reads them).

A contract between ``active/`` (which chooses), the selection file the survey
reads, and ``response_selections``: one list of names, one check.
"""

from affordlake.errors import AffordlakeError

STRATEGIES = ("random", "margin", "lmu", "balanced")
DECISION_STRATEGIES = ("margin", "lmu")  # those that read the model's SVM decision values
# balanced: the one strategy that reached random's final macro AUROC with <= 60% of its
# answers in bench_active.py's full setting (51%, 20 seeds; docs/active-labeling.md)
DEFAULT_STRATEGY = "balanced"
DEFAULT_CAP = 10  # answers per episode (Sheng et al. 2008: repeated labels pay up to ~10)
DEFAULT_DIVERSITY = 1.0


def check_strategy(strategy: str, where: str) -> str:
    """``strategy`` if it is one of ``STRATEGIES``, else a one-line error naming ``where``."""
    if strategy not in STRATEGIES:
        raise AffordlakeError(f"{where}: {strategy!r} is not one of {', '.join(STRATEGIES)}")
    return strategy
