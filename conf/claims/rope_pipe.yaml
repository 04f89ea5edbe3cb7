claims:
  - {text: "pipe: ours keeps the rope on the pipe with less slack than the kinematic baseline", scene: "length_m=1.3", stage: wrap, metric: slack_m, relation: "ours < kinematic", approx: 1.0}
