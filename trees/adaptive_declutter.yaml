bt_cable: 1
name: adaptive_declutter
doc: "Closed-loop decluttering: assess, comb across the cables and open across them, check; re-assess the residual and go again (bounded in attempts and sim time); escalate last"
params:
  # The approach: standoff and tilt as in p4_empty.yaml (docs/fidelity.md, "The
  # policies"); the aim point and the insertion depth come from the measured depth.
  standoff: 7 cm
  tilt: 25 deg
  insert.speed: 2 cm/s
  attempts: 3
  budget: 70 s                # sim time for every attempt together (about 17 s each)
  clearance.threshold: 1 %
  clearance.width: 3 cm
  clearance.height: 1.5 cm
root:
  fallback:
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
                    # A fault of the previous attempt (a protective stop in the cables):
                    # the operator inspects and decides; no fault, no question.
                    - RecoverArm: {arm: chopstick}
                    # What is in the region now (on attempts 2 and 3: the residual).
                    - AssessClutter:
                        id: clutter
                        region_width: "${clearance.width}"
                        region_height: "${clearance.height}"
                        standoff: "${standoff}"
                        tilt: "${tilt}"
                    # Every value below comes from the assessment; the reasons are in
                    # bt_cable/leaves/assess.py and docs/adaptive.md.
                    - MoveToPort: {standoff: "${standoff}", tilt: "${tilt}",
                                   aim_distance: {from: clutter.aim_distance},
                                   lateral: {from: clutter.start_lateral},
                                   vertical: {from: clutter.start_vertical}}
                    - Insert: {depth: {from: clutter.insert_depth}, speed: "${insert.speed}"}
                    - Comb: {length: {from: clutter.comb_length},
                             direction: {from: clutter.across},
                             min_travel: {from: clutter.comb_min_travel}}
                    - Rotate: {angle: {from: clutter.open_roll}}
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
