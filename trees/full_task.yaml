bt_cable: 1
name: full_task
doc: "Declutter with P4 until the port is clear (retry re-parameterized, then ask the operator), insert the transceiver past the open prongs, withdraw"
params:
  rotate.angle: 90 deg
  open.angle: 40 deg
  clearance.threshold: 1 %
  clearance.width: 3 cm
  clearance.height: 1.5 cm
  transceiver.depth: 5.1 cm
root:
  sequence:
    name: FullTask
    children:
      # The gripper arm waits 30 cm out while the chopstick moves, and comes to 15 cm
      # only to look: a joint-space swing straight to 15 cm brings the long fingers'
      # transceiver past the rack post, and at 15 cm its camera housing is within a few
      # mm of the chopstick's way in and out (docs/fidelity.md, "The two arms at the port").
      - ViewPort: {name: LookFromAfar, distance: 30 cm}
      - fallback:
          name: Declutter
          children:
            - retry:
                name: P4UntilClear
                attempts: 3
                # Leaf ids "approach" and "comb" inside p4_empty.yaml: the same sweep from
                # below, then one across the cables that hang from the row above (from
                # 2.5 cm right of the port onto it); each ends on the port, where the Open
                # straddles it.
                vary:
                  - {approach.vertical: 0.8 cm, comb.direction: up}
                  - {approach.vertical: 0 cm, approach.lateral: 2.5 cm, comb.direction: left,
                     comb.length: 2.5 cm, comb.min_travel: 2.2 cm}
                child:
                  sequence:
                    name: P4AndCheck
                    children:
                      # A fault of the previous attempt (a protective stop in the cables):
                      # the operator inspects and decides; no fault, no question.
                      - RecoverArm: {arm: chopstick}
                      - ViewPort: {name: StandBack, distance: 30 cm}
                      - include:
                          file: p4_empty.yaml
                          params:
                            rotate.angle: "${rotate.angle}"
                            open.angle: "${open.angle}"
                      - ViewPort: {name: LookAtPort, distance: 15 cm}
                      - fallback:
                          name: CheckOrReset
                          children:
                            - IsPortClear:
                                threshold: "${clearance.threshold}"
                                region_width: "${clearance.width}"
                                region_height: "${clearance.height}"
                            - force_failure:
                                child:
                                  sequence:
                                    name: ResetChopstick
                                    children:
                                      - ViewPort: {name: StandBack, distance: 30 cm}
                                      - Close
                                      - Withdraw: {distance: 10 cm}
            # No fallback to P3: its last Open spreads the prongs along port x, so one of
            # them stays across the port axis 11-15 cm out, where the camera looks from
            # and the transceiver comes in (docs/fidelity.md, "The two arms at the port").
            - sequence:
                name: AskOperator
                children:
                  - EscalateToOperator:
                      question: "The port is still occluded after three P4 attempts. Clear it by hand and continue, or abort?"
                      timeout: 5 min
                      default: abort
                  - ViewPort: {name: LookAtPort, distance: 15 cm}
                  - IsPortClear:
                      name: IsPortClearAfterOperator
                      threshold: "${clearance.threshold}"
                      region_width: "${clearance.width}"
                      region_height: "${clearance.height}"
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
