bt_cable: 1
name: p2up_occupied
doc: "P2 for an occupied port (paper Table I): Insert -> Rotate -> Open around -> Comb -> Open"
params:
  standoff: 6 cm
  insert.depth: 6 cm
  insert.speed: 2 cm/s
  rotate.angle: 90 deg
  straddle.angle: 15 deg
  reposition.length: 2 cm
  reposition.direction: up
  open.angle: 40 deg
root:
  sequence:
    name: P2Occupied
    children:
      - MoveToPort: {id: approach, standoff: "${standoff}"}
      - Insert: {id: insert, depth: "${insert.depth}", speed: "${insert.speed}"}
      - Rotate: {id: rotate, angle: "${rotate.angle}"}
      - Open: {id: straddle, name: OpenAroundCable, angle: "${straddle.angle}"}
      - Comb: {id: reposition, name: Reposition, length: "${reposition.length}",
               direction: "${reposition.direction}"}
      - Open: {id: open, angle: "${open.angle}"}
