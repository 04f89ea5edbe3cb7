# Ours with the paper's literal prior gains for its PR2 (Sec. VII): K0p = 100 N/m, K0v = 20 N s/m.
defaults:
  - ours
  - _self_

variant: method=ours_paper_prior
params:
  K0p: 100.0
  K0v: 20.0
