# Claims of paper 000 (Sec. IV-D, Tables II-III, Fig. 6), judged by lfd.claims on the
# per-seed results of every sculpting study that runs the claim's plan [scale_n, scale_p]
# (sculpt_interp, sculpt_extrap, sculpt_both, and sculpt_media once per medium).
# Read by the aggregate jobs only. Method tokens: lr, lwr, lwpr, gwdl1, gwdl2, gwdl3.
#
# kind: ordering  relation orders mean errors over seeds ("<" lower, "~" similar, "," free)
#       similar   methods pairwise similar in metric
#       fails     the methods fail the task (outcome below) on a majority of seeds
#       succeeds  ... succeed on a majority of seeds

# Task outcome of one execution, defined once (lfd.claims.task_success): it fails when it
# diverged, or when max_i |x_hat_i - x'_i| leaves the plan by more than this fraction of the
# plan's range (max_i |x'_i|), in depth or in the parallel direction. 10 %: half the change
# the paper's plans make (0.8x, 1.2x demo 3's depth), so a policy that merely repeated
# demo 3 (a groove 25 % too deep for the 0.8x plan, 17 % too shallow for the 1.2x plan)
# fails, and one that generalised does not.
outcome:
  depth_tol: 0.10
  parallel_tol: 0.10

# "~" (similar): means within rtol of the larger, or their difference within z standard
# errors of the seeds' spread. rtol = 0.35: the paper calls LR (0.0020) and LWR (0.0029) in
# Table II "similar", a 31 % gap, the largest it calls similar; its other "similar" pairs
# differ by 3-7 %. The tolerance reads the word as the paper uses it.
similar:
  rtol: 0.35
  z: 2.0

claims:
  # Table II / Fig. 4: interpolation, x'_n = 0.8 x_n^(3)
  - {text: "Table II, E_n: LWPR ≈ GWDL(3) < LR, LWR", plan: [0.8, 1.0], kind: ordering, metric: E_n, relation: "lwpr ~ gwdl3 < lr, lwr"}
  - {text: "Table II, E_n: LR and LWR similar", plan: [0.8, 1.0], kind: similar, metric: E_n, methods: [lr, lwr]}
  - {text: "Sec. IV-D (Fig. 4): neither LR nor LWR achieves the new depth", plan: [0.8, 1.0], kind: fails, direction: normal, methods: [lr, lwr]}
  - {text: "Sec. IV-D (Fig. 4): LWPR and GWDL(3) achieve the new depth accurately", plan: [0.8, 1.0], kind: succeeds, direction: normal, methods: [lwpr, gwdl3]}
  - {text: "Table II, E_p: GWDL(3) lowest", plan: [0.8, 1.0], kind: ordering, metric: E_p, relation: "gwdl3 < lr, lwr, lwpr"}
  - {text: "Table II, E_p: LWPR similar to LWR", plan: [0.8, 1.0], kind: similar, metric: E_p, methods: [lwpr, lwr]}
  # Table III / Fig. 5: extrapolation, x'_n = 1.2 x_n^(3)
  - {text: "Table III, E_n: GWDL(2) < LWPR ≈ LWR < LR", plan: [1.2, 1.0], kind: ordering, metric: E_n, relation: "gwdl2 < lwpr ~ lwr < lr"}
  - {text: "Table III, E_p: GWDL(2) ≈ LR < LWR, LWPR", plan: [1.2, 1.0], kind: ordering, metric: E_p, relation: "gwdl2 ~ lr < lwr, lwpr"}
  - {text: "Sec. IV-D: GWDL with 3 terms fails in extrapolation (the task cannot be achieved)", plan: [1.2, 1.0], kind: fails, direction: both, methods: [gwdl3]}
  - {text: "Sec. IV-D (implied by Table III, Fig. 5): GWDL with 2 terms achieves the extrapolated task", plan: [1.2, 1.0], kind: succeeds, direction: both, methods: [gwdl2]}
  # Fig. 6: new normal and parallel plan, x'_n = 0.8 x_n^(3), x'_p = 1.1 x_p^(3)
  - {text: "Fig. 6, parallel: LWR and LWPR track x'_p best, GWDL(3) larger error", plan: [0.8, 1.1], kind: ordering, metric: E_p, relation: "lwr, lwpr < gwdl3"}
