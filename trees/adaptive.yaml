bt_cable: 1
name: adaptive
doc: "Adaptive decluttering of an empty port: the wrist camera on the port axis, then assess, part, check, and plan each retry from the cables left"
params:
  retries: 2                  # attempts after the first, each on what the last one left
root:
  sequence:
    name: Adaptive
    children:
      # The gripper arm's wrist camera onto the port axis, where IsPortClear looks from:
      # in two steps, as in full_task.yaml (past the rack post from 30 cm out).
      - ViewPort: {name: LookFromAfar, distance: 30 cm}
      - ViewPort: {name: LookAtPort, distance: 15 cm}
      - include: {file: adaptive_declutter.yaml, params: {retries: "${retries}"}}
