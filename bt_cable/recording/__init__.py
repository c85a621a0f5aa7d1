"""Recording of runs: tick log, snapshots, renderers, failure attribution, run folders."""
