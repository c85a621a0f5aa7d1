bt_eval: 1
name: table2
# Paper Table II on the faithful rack with inextensible cables (docs/fidelity.md, "Cable
# length"): P1-P4 on empty and occupied ports, semi-chaotic scenes, default preset,
# reported seeds 0-99 (seeds outermost: each seed's eight trials run together, so a
# partial store is a paired comparison over its first seeds).
# bt-eval run docs/results/table2/table2.yaml --out docs/results/table2
trees: [p1_empty, p2_empty, p3_empty, p4_empty,
        p1_occupied, p2_occupied, p3_occupied, p4_occupied]
port_states: [empty, occupied]
env_classes: [semi-chaotic]
seeds: "0:100"
presets: [default]
budget: 60 s
clearance: {region_width: 3 cm, region_height: 1.5 cm, threshold: 1 %}
