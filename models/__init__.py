"""Labeling-function models trained from the lake (scikit-learn estimators); none yet."""
