bt_cable: 1
name: adaptive_occupied
doc: "Adaptive decluttering of an occupied port (the order of paper Table I, the values measured): assess, part around the attached cable, check; go again on the residual; escalate last"
params:
  standoff: 7 cm
  tilt: 25 deg
  insert.speed: 2 cm/s
  attempts: 3
  budget: 80 s                # sim time for every attempt together (about 20 s each)
  clearance.threshold: 1 %
  clearance.width: 3 cm
  clearance.height: 1.5 cm
  straddle.angle: 15 deg      # opens around the attached cable (as p4_occupied.yaml)
  reposition.length: 2 cm     # about the transceiver's protrusion (as p4_occupied.yaml)
root:
  sequence:
    name: AdaptiveOccupied
    children:
      - ViewPort: {name: LookFromAfar, distance: 30 cm}
      - ViewPort: {name: LookAtPort, distance: 15 cm}
      - fallback:
          name: Declutter
          children:
            - timeout:
                name: WithinBudget
                duration: "${budget}"
                child:
                  retry:
                    name: UntilClear
                    attempts: "${attempts}"
                    child:
                      sequence:
                        name: Attempt
                        children:
                          - RecoverArm: {arm: chopstick}
                          # The attached cable is the camera's ignore mask: it is not
                          # clutter, and the assessment leaves it out.
                          - AssessClutter:
                              id: clutter
                              region_width: "${clearance.width}"
                              region_height: "${clearance.height}"
                              standoff: "${standoff}"
                              tilt: "${tilt}"
                          - MoveToPort: {standoff: "${standoff}", tilt: "${tilt}",
                                         aim_distance: {from: clutter.aim_distance},
                                         lateral: {from: clutter.start_lateral},
                                         vertical: {from: clutter.start_vertical}}
                          - Insert: {depth: {from: clutter.insert_depth},
                                     speed: "${insert.speed}"}
                          - Comb: {length: {from: clutter.comb_length},
                                   direction: {from: clutter.across},
                                   min_travel: {from: clutter.comb_min_travel}}
                          - Rotate: {angle: {from: clutter.open_roll}}
                          - Open: {name: OpenAroundCable, angle: "${straddle.angle}"}
                          # On past the transceiver, the way the comb went (across the
                          # cables, towards the freer side).
                          - Comb: {name: Reposition, length: "${reposition.length}",
                                   direction: {from: clutter.across}}
                          - Open: {angle: {from: clutter.open_angle}}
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
                      question: "The port is still occluded after adaptive decluttering. Clear it by hand and continue, or abort?"
                      timeout: 5 min
                      default: abort
                  - IsPortClear:
                      name: IsPortClearAfterOperator
                      threshold: "${clearance.threshold}"
                      region_width: "${clearance.width}"
                      region_height: "${clearance.height}"
