bt_cable: 1
name: full_task
doc: "Declutter with P4 until the port is clear (retry re-parameterized, fall back to P3, ask the operator), insert the transceiver, withdraw"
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
      # Two steps: a joint-space swing straight to 15 cm brings the long fingers'
      # transceiver past the rack post; from 30 cm out it stays clear.
      - ViewPort: {name: LookFromAfar, distance: 30 cm}
      - ViewPort: {name: LookAtPort, distance: 15 cm}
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
                      - include:
                          file: p4_empty.yaml
                          params:
                            rotate.angle: "${rotate.angle}"
                            open.angle: "${open.angle}"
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
                                      - Close
                                      - Withdraw: {distance: 10 cm}
            - sequence:
                name: FallBackToP3
                children:
                  - RecoverArm: {arm: chopstick}
                  - include:
                      file: p3_empty.yaml
                      params:
                        open.angle: "${open.angle}"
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
                                  - Close
                                  - Withdraw: {distance: 10 cm}
            - sequence:
                name: AskOperator
                children:
                  - EscalateToOperator:
                      question: "The port is still occluded after P4 and P3. Clear it by hand and continue, or abort?"
                      timeout: 5 min
                      default: abort
                  - IsPortClear:
                      name: IsPortClearAfterOperator
                      threshold: "${clearance.threshold}"
                      region_width: "${clearance.width}"
                      region_height: "${clearance.height}"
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
