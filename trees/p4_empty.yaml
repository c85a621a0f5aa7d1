bt_cable: 1
name: p4_empty
doc: "P4 (paper IV-C): Insert -> Comb -> Rotate -> Open, from the pre-insert pose"
params:
  standoff: 6 cm
  insert.depth: 6 cm
  insert.speed: 2 cm/s
  comb.length: 4 cm
  comb.direction: left
  rotate.angle: 90 deg
  open.angle: 40 deg
root:
  sequence:
    name: P4
    children:
      - MoveToPort: {id: approach, standoff: "${standoff}"}
      - Insert: {id: insert, depth: "${insert.depth}", speed: "${insert.speed}"}
      - Comb: {id: comb, length: "${comb.length}", direction: "${comb.direction}"}
      - Rotate: {id: rotate, angle: "${rotate.angle}"}
      - Open: {id: open, angle: "${open.angle}"}
