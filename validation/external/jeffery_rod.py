"""The Jeffery orbit of validation/jeffery/jeffery-16.toml (L/d = 16: L = 1, d = 1/16, 17
nodes, B = 150, neutrally buoyant, Re 0.1, γ̇ = 1, started at 30° in the shear plane) as a
PyElastica 1.0 rod, coupled to the fluid by explicit direct forcing at its markers
(elastica_filament.py): the variables and the step of the two FMUs jeffery_fmu.py (ghosts at
d/2, as the scene's) and jeffery_centreline_fmu.py (no ghosts). One DoStep of Δt = 0.005 is
SUBSTEPS PyElastica steps; the rod's line density is the fluid's π d²/4 (ρ_s = ρ_f)."""
import numpy as np
from pythonfmu3 import Fmi3Causality, Fmi3Variability, Float64, Dimension
from elastica_filament import ElasticaFilament, PER

N = 17
M = PER * N
D = 1.0 / 16
START = [1.0669873, 1.25, 1.5]
DIRECTION = [0.8660254, 0.5, 0.0]
VOLUME = 27.0
SUBSTEPS = 200


def setup(slave, ghost_radius):
    """The rod and the variables of `slave` (an Fmi3Slave)."""
    slave.time = 0.0
    slave.rod = ElasticaFilament(
        N, 1.0, START, DIRECTION, bending=150.0, diameter=D,
        line_density=np.pi / 4 * D * D, stretch=1e4, shear=1e4, substeps=SUBSTEPS,
        rotational_inertia=100.0, ghost_radius=ghost_radius)
    slave.u = np.zeros((M, 3))
    slave.felt = np.zeros(3)
    slave.stress = 0.0
    rod = slave.rod

    def out(name, size, getter):
        slave.register_variable(Float64(name, causality=Fmi3Causality.output,
                                        variability=Fmi3Variability.continuous,
                                        dimensions=[Dimension(start=str(size))],
                                        getter=getter), nested=False)

    def diagnostic(name, getter):
        slave.register_variable(Float64("diagnostics." + name,
                                        causality=Fmi3Causality.output,
                                        variability=Fmi3Variability.continuous,
                                        getter=getter), nested=False)

    def set_u(v):
        slave.u = np.array(v).reshape(M, 3)

    def orientation():
        x = rod.nodes()
        e = x[-1] - x[0]
        a = np.degrees(np.arctan2(e[1], e[0]))
        return float(a - 180.0 if a > 90.0 else a + 180.0 if a <= -90.0 else a)

    slave.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                    variability=Fmi3Variability.continuous))
    slave.register_variable(Float64("marker-velocities", causality=Fmi3Causality.input,
                                    variability=Fmi3Variability.continuous,
                                    start=[0.0] * (3 * M),
                                    dimensions=[Dimension(start=str(3 * M))],
                                    getter=lambda: list(slave.u.ravel()),
                                    setter=set_u), nested=False)
    out("nodes", 3 * N, lambda: list(rod.nodes().ravel()))
    out("marker-forces", 3 * M, lambda: list(rod.marker_forces.ravel()))
    out("markers", 4 * M, lambda: list(rod.markers().ravel()))
    for k, c in enumerate("xyz"):
        diagnostic("fluid_force_" + c, lambda k=k: float(slave.felt[k]))
    diagnostic("filament_stress_xy", lambda: float(slave.stress))
    diagnostic("mean_end_to_end",
               lambda: float(np.linalg.norm(rod.nodes()[-1] - rod.nodes()[0])))
    diagnostic("mean_orientation_deg", orientation)


def step(slave, current_time, step_size):
    """One coupled step: this step's forces act at the markers of its start."""
    start = slave.rod.markers()
    slave.rod.step(step_size, slave.u)
    w = start[:, 3:]
    f = slave.rod.marker_forces
    slave.felt = -(w * f).sum(axis=0)
    y = start[:, 1]
    ybar = (w[:, 0] * y).sum() / w.sum()
    slave.stress = -(w[:, 0] * f[:, 0] * (y - ybar)).sum() / VOLUME
    slave.time = current_time + step_size
    return True
