bt_eval: 1
name: table4_default_full_task
# Paper VI-D / Table IV: P4 declutters (retries, P3 fallback, operator), the gripper
# inserts while the chopstick holds the cables open, then the chopstick withdraws.
trees: [../../../trees/full_task.yaml]
port_states: [empty]
env_classes: [semi-chaotic, chaotic]
seeds: "0:15"
presets: [default]
budget: 200 s
