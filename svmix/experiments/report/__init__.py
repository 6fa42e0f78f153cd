"""Reports built from run folders: the tables, figures, claims and their statistics.

``build`` writes report.md; ``data`` reads run folders; ``tables``, ``figures`` and
``compare`` make its parts; ``claims`` checks the paper's statements; ``headline``,
``ablation`` and ``parity_targets`` are the cross-study tables.
"""
