bt_eval: 1
name: adaptive
# Issue 14's measurement: the adaptive trees (docs/adaptive.md) on the same scenes as the
# Table II sweep (docs/results/table2: default preset, semi-chaotic, same seeds, so each
# trial pairs with P1-P4's on that scene for McNemar's test). Seeds outermost: a partial
# store is a paired comparison over its first seeds.
# bt-eval run docs/results/adaptive/adaptive.yaml --out docs/results/adaptive --jobs 1
trees:
  - {file: ../../../trees/adaptive.yaml, name: adaptive_empty, port_states: [empty]}
  - {file: ../../../trees/adaptive_occupied.yaml, name: adaptive_occupied, port_states: [occupied]}
port_states: [empty, occupied]
env_classes: [semi-chaotic]
seeds: "0:100"
presets: [default]
budget: 100 s
clearance: {region_width: 3 cm, region_height: 1.5 cm, threshold: 1 %}
