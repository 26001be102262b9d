"""The hanging filament of Huang, Shin & Sung (2007) (scenes/hanging-filament.toml: L = 1,
B = 0.01, Fr = 10, 33 nodes, released from rest at 0.1π from the vertical, hinged top, free
end, no fluid) as a PyElastica 1.0 rod in an FMU: `python -m pythonfmu3 build -f
hanging_fmu.py elastica_filament.py --no-external-tool`. One DoStep of Δt = 1e-3 is 20
PyElastica steps."""
import numpy as np
from pythonfmu3 import Fmi3Slave, Fmi3Causality, Fmi3Variability, Float64, Dimension
from elastica_filament import ElasticaFilament

N = 33
ANGLE = 0.1 * np.pi


class Hanging(Fmi3Slave):
    """A PyElastica Cosserat rod hanging from a hinge under gravity, in vacuum."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.rod = ElasticaFilament(
            N, 1.0, [0.0, 0.0, 0.0], [np.sin(ANGLE), -np.cos(ANGLE), 0.0], bending=0.01,
            diameter=0.02, line_density=1.0, stretch=1e5, shear=1e4,
            gravity=(0.0, -10.0, 0.0), hinged=True, substeps=20)
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("nodes", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.continuous,
                                       dimensions=[Dimension(start=str(3 * N))],
                                       getter=lambda: list(self.rod.nodes().ravel())),
                               nested=False)

    def do_step(self, current_time, step_size):
        self.rod.step(step_size)
        self.time = current_time + step_size
        return True
