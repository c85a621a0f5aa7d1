bt_cable: 1
name: full_task_adaptive
doc: "Declutter adaptively until the port is clear (assess, part, check, go again on the residual, ask the operator), insert the transceiver past the open prongs, withdraw"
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
      # again from what is left within its attempts and sim time, escalate last.
      - include:
          file: adaptive_declutter.yaml
          params:
            clearance.threshold: "${clearance.threshold}"
            clearance.width: "${clearance.width}"
            clearance.height: "${clearance.height}"
      - sequence:
          name: InsertTransceiverFSM
          children:
            # From where LookAtPort left it (the module held 7 cm above the axis, over the
            # switch) straight back until the module is behind the chopstick's prongs
            # (12 cm out), down onto the axis, and in along it between the open prongs to
            # 1 cm before the port. Then the chopstick leaves: its upper prong is where the
            # gripper body (mounted above the fingers) goes in the last 5 cm of the
            # insertion; the module, 1 cm before the port, now keeps the parted cables
            # from falling back in front of it. Then the force-guided states. The believed
            # port is off by the calibration error (sim: port_noise); the spiral covers
            # 6 mm around it. docs/fidelity.md, "The two arms at the port".
            - RetractGripper: {name: BackOutAbovePort, distance: 15 cm}
            - MoveToPreInsert: {name: MoveOntoAxis, standoff: 13 cm}
            - MoveToPreInsert: {name: InBetweenTheProngs, standoff: 1 cm, speed: 3 cm/s}
            - Withdraw: {name: ChopstickOutOfTheWay, distance: 12 cm}
            - Approach: {speed: 5 mm/s, contact_force: 3 N, max_travel: 4 cm}
            - Search: {pattern: spiral, step: 1 mm, radius: 6 mm, speed: 5 mm/s,
                       press_force: 4 N, drop_ratio: 30 %}
            - Align: {direction: down_left, lateral_force: 3 N}
            - InsertTransceiver: {depth: "${transceiver.depth}", speed: 5 mm/s, jam_force: 20 N,
                            seat_window: 3 mm}
            - ReleaseTransceiver
            - RetractGripper: {distance: 8 cm}
      # The chopstick left the cables before the insertion: close it outside them.
      - Close: {name: CloseOutside}
