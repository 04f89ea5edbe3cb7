# Multidimensional DTW of the demos to a reference demo (paper 000 Sec. IV-C).
defaults:
  - align_schema
  - _self_

name: dtw
reference: -1            # the last demo (demo 3 in the paper's numbering)
features: [x_m, f_N]     # channels that drive the alignment (z-normalised per channel)
window: null             # Sakoe-Chiba half-width in samples, null = none
znormalize: true
n_samples: 2000          # samples per aligned demo (null keeps the reference demo's length)
