# Claims of paper 001 checked by the rope_tighten study (read by its aggregate job only).
# relation: methods ordered by the metric ("<": lower), "~": within a factor 1.5.
claims:
  - {text: "Table I, 130 cm: ours leaves the smallest loop", scene: "length_m=1.3", stage: tighten, metric: loop_diameter_m, relation: "ours < force_default_gains < kinematic"}
  - {text: "Table I, 160 cm: ours < default gains + force < kinematic", scene: "length_m=1.6", stage: tighten, metric: loop_diameter_m, relation: "ours < force_default_gains < kinematic"}
  - {text: "Table I, 200 cm: ours < default gains + force < kinematic", scene: "length_m=2.0", stage: tighten, metric: loop_diameter_m, relation: "ours < force_default_gains < kinematic"}
