"""The Jeffery orbit at L/d = 16 (validation/jeffery/jeffery-16.toml) as a PyElastica 1.0 rod
in an FMU, with ghost markers at d/2 as the scene has them (jeffery_rod.py): `python -m
pythonfmu3 build -f jeffery_fmu.py jeffery_rod.py elastica_filament.py --no-external-tool`."""
from pythonfmu3 import Fmi3Slave
import jeffery_rod


class Jeffery(Fmi3Slave):
    """A PyElastica Cosserat rod turning in shear, coupled at its node and ghost markers."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        jeffery_rod.setup(self, ghost_radius=jeffery_rod.D / 2)

    def do_step(self, current_time, step_size):
        return jeffery_rod.step(self, current_time, step_size)
