bt_cable: 1
name: p2_empty
doc: "P2 (paper IV-C): Insert -> Rotate -> Open, from the pre-insert pose"
params:
  standoff: 6 cm
  insert.depth: 6 cm
  insert.speed: 2 cm/s
  rotate.angle: 90 deg
  open.angle: 40 deg
root:
  sequence:
    name: P2
    children:
      - MoveToPort: {id: approach, standoff: "${standoff}"}
      - Insert: {id: insert, depth: "${insert.depth}", speed: "${insert.speed}"}
      - Rotate: {id: rotate, angle: "${rotate.angle}"}
      - Open: {id: open, angle: "${open.angle}"}
