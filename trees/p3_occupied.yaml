bt_cable: 1
name: p3_occupied
doc: "P3 for an occupied port (paper Table I): Insert -> Comb -> Open around -> Comb -> Open"
params:
  # Where the tool goes in (docs/fidelity.md, "The policies"): the tips end 6.8 cm out of
  # the face, just beyond the neighbours' boots (6.2 cm), behind every cable that has
  # left a boot; the tool axis crosses the port axis 9 cm out, among those cables.
  aim: 9 cm
  standoff: 7 cm              # tips start 15.3 cm out of the face, outside the cables
  insert.depth: 9.5 cm        # tips 2.5 cm past the aim point: 6.8 cm out of the face
  insert.speed: 2 cm/s
  start: 0.8 cm               # the Comb starts 0.8 cm below the port axis (port y is
                              # down): below the region as the camera sees it where the
                              # cables are (0.4 cm)
  comb.length: 1.6 cm         # ...and sweeps up through the region to 0.8 cm above it,
  comb.direction: up          # across the cables that run sideways from the same row;
                              # up, so that the cables hanging from above rest on the
                              # tool as it lifts them (down, they follow it into view)
  comb.min_travel: 1.4 cm     # past the region's far edge: the region has been swept
  straddle.angle: 15 deg      # opens around the attached cable (about its diameter)
  reposition.length: 2 cm     # about the transceiver's protrusion
  reposition.direction: down
  open.angle: 40 deg
root:
  sequence:
    name: P3Occupied
    children:
      - MoveToPort: {id: approach, standoff: "${standoff}", aim_distance: "${aim}", vertical: "${start}"}
      - Insert: {id: insert, depth: "${insert.depth}", speed: "${insert.speed}"}
      - Comb: {id: comb, length: "${comb.length}", direction: "${comb.direction}",
               min_travel: "${comb.min_travel}"}
      - Open: {id: straddle, name: OpenAroundCable, angle: "${straddle.angle}"}
      - Comb: {id: reposition, name: Reposition, length: "${reposition.length}",
               direction: "${reposition.direction}"}
      - Open: {id: open, angle: "${open.angle}"}
