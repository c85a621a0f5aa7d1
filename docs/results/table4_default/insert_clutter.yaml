bt_eval: 1
name: table4_default_insert_clutter
# Paper VI-D: insertion straight into the clutter, no decluttering.
trees: [../../../trees/insert_only.yaml]
port_states: [empty]
env_classes: [semi-chaotic, chaotic]
seeds: "0:15"
presets: [default]
budget: 120 s
