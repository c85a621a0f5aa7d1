bt_cable: 1
name: full_task_adaptive
doc: "Declutter adaptively until the port is clear (assess, part, check, go again on the residual, ask the operator), insert the transceiver, withdraw"
params:
  clearance.threshold: 1 %
  clearance.width: 3 cm
  clearance.height: 1.5 cm
  transceiver.depth: 5.1 cm
root:
  sequence:
    name: FullTask
    children:
      # Two steps: a joint-space swing straight to 15 cm brings the long fingers'
      # transceiver past the rack post; from 30 cm out it stays clear.
      - ViewPort: {name: LookFromAfar, distance: 30 cm}
      - ViewPort: {name: LookAtPort, distance: 15 cm}
      # Adaptive decluttering (trees/adaptive_declutter.yaml): assess, part, check, go
      # again on the residual within its attempts and sim time, escalate last.
      - include:
          file: adaptive_declutter.yaml
          params:
            clearance.threshold: "${clearance.threshold}"
            clearance.width: "${clearance.width}"
            clearance.height: "${clearance.height}"
      - sequence:
          name: InsertTransceiverFSM
          children:
            # From where LookAtPort left it onto the port axis 10 cm out (beyond the row
            # above's boots, 6.2 cm out), in along it, then the force-guided states. The
            # believed port is off by the calibration error (sim: port_noise); the spiral
            # covers 6 mm around it.
            - MoveToPreInsert: {name: MoveOntoAxis, standoff: 10 cm}
            - MoveToPreInsert: {standoff: 2.5 cm, speed: 3 cm/s}
            - Approach: {speed: 5 mm/s, contact_force: 3 N, max_travel: 4 cm}
            - Search: {pattern: spiral, step: 1 mm, radius: 6 mm, speed: 5 mm/s,
                       press_force: 4 N, drop_ratio: 30 %}
            - Align: {direction: down_left, lateral_force: 3 N}
            - InsertTransceiver: {depth: "${transceiver.depth}", speed: 5 mm/s, jam_force: 20 N,
                            seat_window: 3 mm}
            - ReleaseTransceiver
            - RetractGripper: {distance: 8 cm}
      - sequence:
          name: WithdrawChopstick
          children:
            # A cable pinched between the closing prongs (it happens after the insertion):
            # open a little to let it go, back out, and close outside the cables.
            - fallback:
                name: CloseOrLetGo
                children:
                  - Close
                  - Open: {name: LetGo, angle: 10 deg}
            - Withdraw: {distance: 12 cm}
            - Close: {name: CloseOutside}
