"""The Jeffery orbit at L/d = 16 as a PyElastica 1.0 rod in an FMU coupled at its centreline
only (all five markers of a node at the node: no couple from the flow; jeffery_rod.py):
`python -m pythonfmu3 build -f jeffery_centreline_fmu.py jeffery_rod.py elastica_filament.py
--no-external-tool`."""
from pythonfmu3 import Fmi3Slave
import jeffery_rod


class JefferyCentreline(Fmi3Slave):
    """A PyElastica Cosserat rod turning in shear, coupled at its centreline."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        jeffery_rod.setup(self, ghost_radius=0.0)

    def do_step(self, current_time, step_size):
        return jeffery_rod.step(self, current_time, step_size)
