"""Shared checks of partially labelled targets (unlabelled = -1, scikit-learn's convention)."""

from __future__ import annotations

import numpy as np
from sklearn.utils.multiclass import check_classification_targets


def check_partial_labels(y, owner: str, min_classes: int = 2):
    """Validate ``y`` (-1 = unlabelled); return the labelled mask and the labelled classes.

    Raises ``ValueError`` for continuous targets, no labelled sample, or fewer than
    ``min_classes`` labelled classes, naming ``owner`` and what to do.
    """
    check_classification_targets(y)
    lab = y != -1
    if not lab.any():
        raise ValueError(
            f"{owner}: y has no labelled sample (every entry is -1); label at "
            "least one point of each class."
        )
    classes = np.unique(y[lab])
    if classes.size < min_classes:
        raise ValueError(
            f"{owner} needs labelled points of at least {min_classes} classes; got "
            f"{classes.size} class ({classes.tolist()})."
        )
    return lab, classes
