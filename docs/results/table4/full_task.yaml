bt_eval: 1
name: table4_full_task
# Paper VI-D / Table IV: P4 declutters (three attempts, then the operator), the gripper
# comes in between the open prongs, the chopstick withdraws, the module is seated.
trees: [../../../trees/full_task.yaml]
port_states: [empty]
env_classes: [semi-chaotic, chaotic]
seeds: "0:15"
presets: [small]
budget: 200 s
