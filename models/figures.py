"""Fig. 9: ROC curves of the per-label SVMs, one panel per feature set (matplotlib, Agg)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

PANELS = (
    ("actions", "(a) actions"),
    ("effects", "(b) effects"),
    ("combined", "(c) actions + effects"),
)


def roc_figure(valid_labels: dict, title: str) -> Figure:
    """Three panels: one pooled out-of-fold ROC curve per label, their macro curve, the
    per-fold macro-average curve (the paper's "k-fold macro-average", ± 1 sd over the
    folds shaded), the chance diagonal."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 5), sharey=True)
    for ax, (name, heading) in zip(axes, PANELS, strict=True):
        entry = valid_labels[name]
        for label, result in entry["per_label"].items():
            ax.plot(result["roc"]["fpr"], result["roc"]["tpr"], lw=1.2,
                    label=f"{label} ({result['auroc']:.2f})")  # fmt: skip
        macro = entry["macro_roc"]
        ax.plot(macro["fpr"], macro["tpr"], color="black", lw=2.5,
                label=f"macro, pooled ({entry['macro_auroc']:.2f})")  # fmt: skip
        folds = entry.get("fold_macro")
        if folds and folds["tpr"]:  # models trained before issue 27 have none
            mean, sd = np.array(folds["tpr"]), np.array(folds["tpr_sd"])
            ax.fill_between(folds["fpr"], np.clip(mean - sd, 0, 1), np.clip(mean + sd, 0, 1),
                            color="tab:purple", alpha=0.2, lw=0)  # fmt: skip
            ax.plot(folds["fpr"], mean, color="tab:purple", lw=2.5, ls="-.",
                    label=f"macro, per fold ({folds['auroc']:.2f} ± {folds['auroc_sd']:.2f})")  # fmt: skip
        ax.plot([0, 1], [0, 1], "--", color="grey", lw=1, label="chance")
        ax.set_title(heading)
        ax.set_xlabel("false positive rate")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.01)
        ax.set_aspect("equal")
        ax.legend(loc="lower right", fontsize=8, title="AUROC")
    axes[0].set_ylabel("true positive rate")
    fig.suptitle(title)
    fig.tight_layout()
    return fig
