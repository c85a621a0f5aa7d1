bt_eval: 1
name: table4_default_insert_cables_clear
# Paper VI-D "Neighbours, Cables Clear": the neighbours' transceivers and cables are
# there, but held out of the gripper's way (sim: the gripper arm does not touch cables).
trees: [../../../trees/insert_only.yaml]
port_states: [empty]
env_classes: [semi-chaotic]
seeds: "0:30"
presets: [default]
budget: 120 s
backend: {cable_contact: false}
