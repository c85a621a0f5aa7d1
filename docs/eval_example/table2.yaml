# Paper Table II: P1-P4 on empty and occupied ports, semi-chaotic scenes, default preset.
# bt-eval run docs/eval_example/table2.yaml --out runs/eval/table2
# bt-eval report runs/eval/table2
bt_eval: 1
name: table2
trees: [p1_empty, p2_empty, p3_empty, p4_empty,
        p1_occupied, p2_occupied, p3_occupied, p4_occupied]
port_states: [empty, occupied]
env_classes: [semi-chaotic]
seeds: "0:500"
presets: [default]
budget: 60 s
clearance: {region_width: 3 cm, region_height: 1.5 cm, threshold: 1 %}
