"""A third-party FMU for `cosim conform --fmu` (tests/tests/fmu.rs), built at test time with
pythonfmu3 (`python -m pythonfmu3 build -f rigid_rod_fmu.py --no-external-tool --handle-state
--serialize-state`), written without the project's code: the simplest structure that takes
part in the coupling, a massless rigid rod held by the fluid alone.

The rod (17 nodes, 5 markers a node at the node: the suite's fibre, placed as its scenes place
it) moves with the rigid motion nearest to the marker velocities u it is given, the mean
translation v and the rotation w = I⁺ Σ r × (u − v) (least squares weighted by the markers'
spreading weights, r from their weighted centre; I = Σ |r|² 1 − r rᵀ, whose pseudo-inverse
leaves the spin about the axis, which no marker samples, at zero). Its
markers' velocities are U = v + w × r, and it pushes on the fluid with the direct forcing
F = (U − u)/Δt, which has no net force and no net torque: a free rod, neutrally buoyant and
without inertia. U is the output `structure-velocities` (the rod resists every departure from
a rigid motion), so a host that iterates the step converges the fluid to move rigidly with
the rod at every marker. The FMU state (Get/Set and Serialize) holds the nodes, the time, the
inputs and the outputs.
"""
import numpy as np
from pythonfmu3 import Fmi3Slave, Fmi3Causality, Fmi3Variability, Float64, Dimension

N, L, PER = 17, 1.0, 5
M = N * PER
START = np.array([0.5, 0.65, 1.0])
T = np.array([1.0, 0.7, 0.0]); T /= np.linalg.norm(T)
D = 0.125
W = np.pi / 4 * D ** 2 * L / (N - 1) / PER
# End nodes carry half a segment.
WEIGHTS = np.full(N, W); WEIGHTS[[0, -1]] *= 0.5
WEIGHTS = np.repeat(WEIGHTS, PER)


class RigidRod(Fmi3Slave):
    """A free rigid rod of 17 nodes forced rigidly by the fluid (direct forcing)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.volume = 8.0
        s = np.linspace(0.0, L, N)
        self.x = START + s[:, None] * T
        self.u = np.zeros(3 * M)
        self.f = np.zeros(3 * M)
        self.U = np.zeros(3 * M)
        self.stress = 0.0
        self.felt = np.zeros(3)

        def out(name, size, getter):
            self.register_variable(Float64(name, causality=Fmi3Causality.output,
                                           variability=Fmi3Variability.continuous,
                                           dimensions=[Dimension(start=str(size))],
                                           getter=getter), nested=False)

        def diagnostic(name, getter):
            self.register_variable(Float64("diagnostics." + name,
                                           causality=Fmi3Causality.output,
                                           variability=Fmi3Variability.continuous,
                                           getter=getter), nested=False)

        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("volume", causality=Fmi3Causality.parameter,
                                       variability=Fmi3Variability.fixed, start=8.0,
                                       description="the fluid box's volume (the stress's)"))
        self.register_variable(Float64("marker-velocities", causality=Fmi3Causality.input,
                                       variability=Fmi3Variability.continuous,
                                       start=[0.0] * (3 * M),
                                       dimensions=[Dimension(start=str(3 * M))],
                                       getter=lambda: list(self.u),
                                       setter=lambda v: setattr(self, "u", np.array(v))),
                               nested=False)
        out("nodes", 3 * N, lambda: list(self.x.ravel()))
        out("marker-forces", 3 * M, lambda: list(self.f))
        out("markers", 4 * M, self.markers)
        out("structure-velocities", 3 * M, lambda: list(self.U))
        for k, c in enumerate("xyz"):
            diagnostic("fluid_force_" + c, lambda k=k: float(self.felt[k]))
        diagnostic("filament_stress_xy", lambda: float(self.stress))
        diagnostic("mean_end_to_end", lambda: float(np.linalg.norm(self.x[-1] - self.x[0])))
        diagnostic("mean_orientation_deg", self.orientation)

    def markers(self):
        m = np.repeat(self.x, PER, axis=0)
        return list(np.hstack([m, WEIGHTS[:, None]]).ravel())

    def orientation(self):
        e = self.x[-1] - self.x[0]
        a = np.degrees(np.arctan2(e[1], e[0]))
        return float(a - 180.0 if a > 90.0 else a + 180.0 if a <= -90.0 else a)

    def do_step(self, current_time, step_size):
        p = np.repeat(self.x, PER, axis=0)
        u = self.u.reshape(-1, 3)
        g = WEIGHTS[:, None] / WEIGHTS.sum()
        c = (g * p).sum(axis=0)
        r = p - c
        v = (g * u).sum(axis=0)
        inertia = (g[:, 0] * (r * r).sum(axis=1)).sum() * np.eye(3) - r.T @ (g * r)
        w = np.linalg.pinv(inertia, rcond=1e-12) @ (g * np.cross(r, u - v)).sum(axis=0)
        U = v + np.cross(w, r)
        f = (U - u) / step_size
        self.U = U.ravel()
        self.f = f.ravel()
        # The force the rod feels is minus the force the fluid receives, Σ w F.
        self.felt = -(WEIGHTS[:, None] * f).sum(axis=0)
        self.stress = -(WEIGHTS * f[:, 0] * (p[:, 1] - c[1])).sum() / self.volume
        # The rigid motion over the step: rotation by w Δt about the centre (Rodrigues), then
        # the translation v Δt.
        angle = np.linalg.norm(w) * step_size
        xc = self.x - c
        if angle > 0.0:
            k = w / np.linalg.norm(w)
            xc = (xc * np.cos(angle) + np.cross(k, xc) * np.sin(angle)
                  + np.outer(xc @ k, k) * (1.0 - np.cos(angle)))
        self.x = c + v * step_size + xc
        self.time = current_time + step_size
        return True

    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        # pythonfmu3 serializes the state as JSON: lists of floats (written as their shortest
        # round-trip decimal, so a restart is bit for bit).
        state.update(x=self.x.tolist(), u=self.u.tolist(), f=self.f.tolist(),
                     U=self.U.tolist(), felt=self.felt.tolist(), stress=float(self.stress),
                     time=float(self.time))
        return state

    def _set_fmu_state(self, state):
        for name in ("x", "u", "f", "U", "felt"):
            setattr(self, name, np.array(state[name]))
        self.stress, self.time = state["stress"], state["time"]
