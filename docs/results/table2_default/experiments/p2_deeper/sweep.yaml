bt_eval: 1
name: p2_deeper
# Experiment: P2 with the tips 6.6 cm before the face (insert 6.9 cm) instead of 7.5 cm,
# on the first 8 default scenes: do the innermost harness cables get captured?
trees:
  - {file: p2_empty, name: p2deep, set: {insert.depth: 6.9 cm}, port_states: [empty]}
port_states: [empty]
seeds: "0:8"
presets: [default]
