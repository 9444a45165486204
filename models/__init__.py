"""Labeling functions trained from the lake (scikit-learn), action selection, results report."""
