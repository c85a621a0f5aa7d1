bt_cable: 1
name: p1_occupied
doc: "P1 for an occupied port (paper Table I): Insert -> Open around the cable -> Comb -> Open"
params:
  standoff: 6 cm
  insert.depth: 6 cm
  insert.speed: 2 cm/s
  straddle.angle: 15 deg      # opens around the attached cable (about its diameter)
  reposition.length: 2 cm     # about the transceiver's protrusion
  reposition.direction: down
  open.angle: 40 deg
root:
  sequence:
    name: P1Occupied
    children:
      - MoveToPort: {id: approach, standoff: "${standoff}"}
      - Insert: {id: insert, depth: "${insert.depth}", speed: "${insert.speed}"}
      - Open: {id: straddle, name: OpenAroundCable, angle: "${straddle.angle}"}
      - Comb: {id: reposition, name: Reposition, length: "${reposition.length}",
               direction: "${reposition.direction}"}
      - Open: {id: open, angle: "${open.angle}"}
