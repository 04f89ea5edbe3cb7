"""Matplotlib figures (paper figure look-alikes), Agg backend, headless."""

import matplotlib

matplotlib.use("Agg", force=False)
