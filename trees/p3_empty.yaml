bt_cable: 1
name: p3_empty
doc: "P3 (paper IV-C): Insert -> Comb -> Open, from the pre-insert pose"
params:
  standoff: 6 cm
  insert.depth: 6 cm
  insert.speed: 2 cm/s
  comb.length: 4 cm
  comb.direction: left
  open.angle: 40 deg
root:
  sequence:
    name: P3
    children:
      - MoveToPort: {id: approach, standoff: "${standoff}"}
      - Insert: {id: insert, depth: "${insert.depth}", speed: "${insert.speed}"}
      - Comb: {id: comb, length: "${comb.length}", direction: "${comb.direction}"}
      - Open: {id: open, angle: "${open.angle}"}
