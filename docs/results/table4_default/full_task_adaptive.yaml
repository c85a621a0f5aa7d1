bt_eval: 1
name: table4_default_full_task_adaptive
# Paper VI-D / Table IV with adaptive decluttering (trees/full_task_adaptive.yaml: assess,
# part, check, plan the next attempt from what is left, then the operator; the gripper
# comes in between the open prongs, the chopstick withdraws, the module is seated). The
# same scenes as full_task.yaml's sweep beside it.
trees: [../../../trees/full_task_adaptive.yaml]
port_states: [empty]
env_classes: [semi-chaotic, chaotic]
seeds: "0:15"
presets: [default]
budget: 200 s
