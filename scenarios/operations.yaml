# docs/operations.md's worked example: the paper's plant and MPC (scenarios/paper.yaml for every other field),
# operated as a process controller is. Times are on the run's clock (training t = 0 ... 100 s, then control).
controller:
  law: mpc
  horizon: 20
operations:
  - {at: 600.0, node: controller, set: {control_mode: manual, setpoint_tracking: true}}   # manual: the flows in force
                                                                            # held, the reference tracks L y
  - {at: 650.0, node: controller, set: {manual_flows: [4.0e-5, 5.5e-5]}}    # the operator raises pump 1
  - {at: 800.0, node: controller, set: {control_mode: auto}}                        # back to auto, bumpless
  - {at: 1000.0, node: controller, set: {horizon: 40}}                      # retune the horizon
