bt_cable: 1
name: adaptive_declutter
doc: "Closed-loop decluttering: assess, comb across the cables and open across them, check; if cables are left, measure them while the prongs still hold the rest and plan the next attempt from them (bounded in attempts and sim time); escalate last"
params:
  # The approach: standoff and tilt as in p4_empty.yaml (docs/fidelity.md, "The
  # policies"); the aim point and the insertion depth come from the measured cables.
  standoff: 7 cm
  tilt: 25 deg
  insert.speed: 2 cm/s
  retries: 2                  # attempts after the first, each on what the last one left
  budget: 70 s                # sim time for every attempt together (about 20 s each)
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
            sequence:
              name: Attempts
              children:
                - RecoverArm: {arm: chopstick}
                # What is in the region.
                - AssessClutter:
                    id: clutter
                    region_width: "${clearance.width}"
                    region_height: "${clearance.height}"
                    standoff: "${standoff}"
                    tilt: "${tilt}"
                - fallback:
                    name: FirstOrOnTheResidual
                    children:
                      # Every value below comes from the assessment; the reasons are in
                      # bt_cable/leaves/assess.py and docs/adaptive.md.
                      - sequence:
                          name: FirstAttempt
                          children:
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
                            - Open: {angle: {from: clutter.open_angle}}
                            - IsPortClear:
                                threshold: "${clearance.threshold}"
                                region_width: "${clearance.width}"
                                region_height: "${clearance.height}"
                      # Cables are left. Once the chopstick closes and backs out, the
                      # cables it moved spring back, and an assessment then sees the
                      # first scene again: a next attempt planned from it repeats the
                      # first, which the simulation does to the pixel. So the cables
                      # left are measured now, while the prongs still hold the rest, and
                      # the next attempt is planned from them: where they lie (aim,
                      # depth), which way they run and which side is free (comb, rotate,
                      # open). It is the plan for what the last plan did not clear.
                      - retry:
                          name: OnTheResidual
                          attempts: "${retries}"
                          child:
                            sequence:
                              name: Again
                              children:
                                - AssessClutter:
                                    id: residual
                                    name: AssessWhatIsLeft
                                    region_width: "${clearance.width}"
                                    region_height: "${clearance.height}"
                                    standoff: "${standoff}"
                                    tilt: "${tilt}"
                                # A fault of the last attempt (a protective stop in the
                                # cables): the operator inspects and decides.
                                - RecoverArm: {arm: chopstick}
                                - Close
                                - Withdraw: {distance: 10 cm}
                                - MoveToPort: {standoff: "${standoff}", tilt: "${tilt}",
                                               aim_distance: {from: residual.aim_distance},
                                               lateral: {from: residual.start_lateral},
                                               vertical: {from: residual.start_vertical}}
                                - Insert: {depth: {from: residual.insert_depth},
                                           speed: "${insert.speed}"}
                                - Comb: {length: {from: residual.comb_length},
                                         direction: {from: residual.across},
                                         min_travel: {from: residual.comb_min_travel}}
                                - Rotate: {angle: {from: residual.open_roll}}
                                - Open: {angle: {from: residual.open_angle}}
                                - IsPortClear:
                                    threshold: "${clearance.threshold}"
                                    region_width: "${clearance.width}"
                                    region_height: "${clearance.height}"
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
