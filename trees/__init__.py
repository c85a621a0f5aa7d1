"""The shipped behaviour trees (YAML): the paper's policies P1-P4 and the full task."""
