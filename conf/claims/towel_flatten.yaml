claims:
  - {text: "towels: the kinematic baseline straightens less than ours (68 x 42)", scene: "width_m=0.68,height_m=0.42", stage: straighten, metric: coverage, relation: "kinematic < ours", approx: 1.0}
  - {text: "towels: the kinematic baseline straightens less than ours (76 x 45)", scene: "width_m=0.76,height_m=0.45", stage: straighten, metric: coverage, relation: "kinematic < ours", approx: 1.0}
  - {text: "towels: the kinematic baseline straightens less than ours (90 x 42)", scene: "width_m=0.9,height_m=0.42", stage: straighten, metric: coverage, relation: "kinematic < ours", approx: 1.0}
