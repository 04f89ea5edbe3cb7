claims:
  - {text: "whiteboard: kinematic leaves the board dirtier than ours", scene: "default", stage: erase, metric: erased_fraction, relation: "kinematic < ours", approx: 1.0}
