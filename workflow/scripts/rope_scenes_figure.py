"""Figure of the rope test scenes of Table I (docs/figures/rope_test_scenes.png).

Builds the test scene of study seed 0 at 1.3, 1.6 and 2.0 m (the world as the studies build it,
after settling) and plots the ropes top-down with the camera's view of the table.

    python workflow/scripts/rope_scenes_figure.py [--out docs/figures/rope_test_scenes.png]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from lfd.plots.deformable import plot_rope_scenes
from lfd.plots.sculpt import save_figure
from lfd.sim.rope import RopeWorld
from lfd.tasks import scene_seed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures/rope_test_scenes.png")
    ap.add_argument("--seed", type=int, default=0, help="study seed (its test scene seed is used)")
    args = ap.parse_args(argv)
    scenes, foot = {}, None
    for L in (1.3, 1.6, 2.0):
        with RopeWorld({"length_m": L, "mode": "floating"}, seed=scene_seed(args.seed)) as w:
            nodes = w.nodes()
            cam = w.camera()
        half_h = cam.eye[2] * math.tan(math.radians(cam.fov_deg) / 2)
        half_w = half_h * cam.width / cam.height
        scenes[f"{L:.1f} m (ends {np.linalg.norm(nodes[-1] - nodes[0]):.2f} m apart)"] = nodes
        if L == 2.0:
            foot = (cam.target[0] - half_w, cam.target[0] + half_w, cam.target[1] - half_h, cam.target[1] + half_h)
    save_figure(plot_rope_scenes(scenes, foot), Path(args.out))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
