bt_eval: 1
name: occupied_centred
# Experiment: P2-occupied with its final Open centred on the port. As written (Table II),
# the 2 cm reposition Comb leaves the upper prong of the 40 deg Open on the port axis.
# centred: reposition 2 mm (the least a Comb takes), prongs at +-2.05 cm around the port;
# wide: reposition 2 cm as written, final Open 70 deg (prongs 2.8 cm from the tool axis).
trees:
  - {file: p2_occupied, name: p2occ_centred, set: {reposition.length: 2 mm},
     port_states: [occupied]}
  - {file: p2_occupied, name: p2occ_wide, set: {open.angle: 70 deg}, port_states: [occupied]}
port_states: [occupied]
seeds: "0:16"
presets: [default]
