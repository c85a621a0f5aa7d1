bt_cable: 1
name: insert_only
doc: "Standalone transceiver insertion (paper VI-D): look at the port, come onto its axis, then Approach, Search, Align, Insert; no decluttering"
params:
  transceiver.depth: 5.1 cm
root:
  sequence:
    name: InsertTransceiverFSM
    children:
      # Two steps: a joint-space swing straight to 15 cm brings the long fingers'
      # transceiver past the rack post; from 30 cm out it stays clear.
      - ViewPort: {name: LookFromAfar, distance: 30 cm}
      - ViewPort: {name: LookAtPort, distance: 15 cm}
      # The way full_task.yaml comes in (docs/fidelity.md, "The two arms at the port"):
      # from the viewing pose (the module 7 cm above the axis, over the switch) straight
      # back 15 cm, down onto the axis 13 cm out, then in along it. A straight move from
      # the viewing pose onto the axis passes the boot and pull tab of the port above
      # (they reach 6.2 cm out of the face), and the collision check refuses it.
      - RetractGripper: {name: BackOutAbovePort, distance: 15 cm}
      - MoveToPreInsert: {name: MoveOntoAxis, standoff: 13 cm}
      - MoveToPreInsert: {standoff: 2.5 cm, speed: 3 cm/s}
      - Approach: {speed: 5 mm/s, contact_force: 3 N, max_travel: 4 cm}
      - Search: {pattern: spiral, step: 1 mm, radius: 6 mm, speed: 5 mm/s,
                 press_force: 4 N, drop_ratio: 30 %}
      - Align: {direction: down_left, lateral_force: 3 N}
      - InsertTransceiver: {depth: "${transceiver.depth}", speed: 5 mm/s, jam_force: 20 N,
                            seat_window: 3 mm}
      - ReleaseTransceiver
      - RetractGripper: {distance: 8 cm}
