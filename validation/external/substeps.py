"""The PyElastica rod of jeffery_rod.py in a prescribed shear u = (y − 1.5, 0, 0), no fluid:
100 coupling steps of Δt = 0.005 for sub-step counts and rotational-inertia scalings, the
angle it turned to and its end-to-end length (validation/external/README.md, "What the rod
is"). Run with the venv run.sh makes: OUT/venv/bin/python validation/external/substeps.py
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from elastica_filament import ElasticaFilament  # noqa: E402

D = 1.0 / 16
for substeps, inertia in ((200, 100.0), (800, 10.0), (100, 100.0), (200, 10.0), (1000, 1.0)):
    rod = ElasticaFilament(17, 1.0, [1.0669873, 1.25, 1.5], [0.8660254, 0.5, 0.0],
                           bending=150.0, diameter=D, line_density=np.pi / 4 * D * D,
                           stretch=1e4, shear=1e4, substeps=substeps,
                           rotational_inertia=inertia, ghost_radius=D / 2)
    with np.errstate(all="ignore"):
        for _ in range(100):
            m = rod.markers()
            u = np.zeros((len(m), 3))
            u[:, 0] = m[:, 1] - 1.5
            rod.step(0.005, u)
    x = rod.nodes()
    e = x[-1] - x[0]
    print(f"{substeps} sub-steps, rotational inertia ×{inertia:g}: turned to "
          f"{np.degrees(np.arctan2(e[1], e[0])):.3f}°, end to end {np.linalg.norm(e):.7f}")
