bt_eval: 1
name: table4_insert_clutter
# Paper VI-D: insertion straight into the clutter, no decluttering.
trees: [../../../trees/insert_only.yaml]
port_states: [empty]
env_classes: [semi-chaotic, chaotic]
seeds: "0:15"
presets: [small]
budget: 120 s
