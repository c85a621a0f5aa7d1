bt_eval: 1
name: adaptive_residual
# Issue 14's measurement of the adaptive tree whose retries are planned from what the last
# attempt left (docs/adaptive.md, "The loop"), on the same scenes as the Table II sweep
# (docs/results/table2: default preset, semi-chaotic, same seeds, so each trial pairs with
# P1-P4's on that scene for McNemar's test). The occupied-port tree did not change; its
# trials are in docs/results/adaptive. Seeds outermost: a partial store is a paired
# comparison over its first seeds.
# bt-eval run docs/results/adaptive_residual/adaptive.yaml --out docs/results/adaptive_residual --jobs 1
trees:
  - {file: ../../../trees/adaptive.yaml, name: adaptive_empty, port_states: [empty]}
port_states: [empty]
env_classes: [semi-chaotic]
seeds: "0:100"
presets: [default]
budget: 100 s
clearance: {region_width: 3 cm, region_height: 1.5 cm, threshold: 1 %}
