bt_cable: 1
name: p1_empty
doc: "P1 (paper IV-C): Insert -> Open, from the pre-insert pose in front of the port"
params:
  standoff: 6 cm
  insert.depth: 6 cm
  insert.speed: 2 cm/s
  open.angle: 40 deg
root:
  sequence:
    name: P1
    children:
      - MoveToPort: {id: approach, standoff: "${standoff}"}
      - Insert: {id: insert, depth: "${insert.depth}", speed: "${insert.speed}"}
      - Open: {id: open, angle: "${open.angle}"}
