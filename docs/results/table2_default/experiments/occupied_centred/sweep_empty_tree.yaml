bt_eval: 1
name: occupied_empty_tree
# Experiment: the empty-port P2 (no added steps) on the same occupied scenes: do the
# added steps or the attached cable itself keep the occupied ports covered?
trees:
  - {file: p2_empty, name: p2empty_on_occupied, port_states: [occupied]}
port_states: [occupied]
seeds: "0:16"
presets: [default]
