"""A PyElastica 1.0 Cosserat rod as this project's filament, for an FMU built with pythonfmu3
(hanging_fmu.py, jeffery_fmu.py; validation/external/README.md).

The rod is PyElastica's own: `CosseratRod.straight_rod` (bending, twist, stretch and shear),
advanced by its `PositionVerlet` stepper, sub-stepped inside each fluid step (the coupling
step Δt) with its own, much smaller step. Nothing of the project's code is used. The rod's
bending stiffness is the scene's B (E = 4B/(π r⁴)); its stretch and shear stiffnesses are set
to EA and GA (PyElastica's `shear_matrix`), large enough for the strain to stay small and
small enough for an explicit sub-step of tens of microseconds; the cross-sections'
rotational inertia may be scaled up (`rotational_inertia`) for the same reason.

Coupling to the fluid (explicit, the paper's one-shot direct forcing, as the native node's
`explicit` scheme): five markers a node, the node and four ghosts at ±r n₁, ±r n₂ (n₁, n₂
from the rod's own directors; all five at the node with `ghost_radius` 0: a centreline),
weight w = (π/4) d² Δs/5 each (half at the end nodes). Over a fluid step the marker
velocities u are held; each sub-step forces every marker by F_m = (U_m − u_m)/Δt (ρ_f = 1),
U_m = v_i + ω_i × r_g the rod's velocity there (v_i the node's, ω_i its cross-section's,
from PyElastica's angular velocities), and applies to node i the force −Σ_m w F_m and to its
elements the couple −Σ_g r_g × w F_g (in PyElastica's material frame); the markers' forces,
averaged over the sub-steps, are what the fluid is given (action and reaction balance to
round-off).
"""
import numpy as np
import elastica as ea

PER = 5


class _Simulator(ea.BaseSystemCollection, ea.Constraints, ea.Forcing):
    pass


class _Held(ea.NoForces):
    """External forces and torques set from outside before each sub-step (the fluid's drag
    and couple, gravity)."""

    def __init__(self, forces, torques):
        super().__init__()
        self.forces = forces
        self.torques = torques

    def apply_forces(self, system, time=0.0):
        system.external_forces += self.forces

    def apply_torques(self, system, time=0.0):
        system.external_torques += self.torques


class ElasticaFilament:
    def __init__(self, nodes, length, start, direction, bending, diameter, line_density,
                 stretch, shear, gravity=(0.0, 0.0, 0.0), hinged=False, substeps=1,
                 rotational_inertia=1.0, ghost_radius=0.0):
        self.n = nodes
        self.substeps = substeps
        self.gravity = np.array(gravity, dtype=float)
        t = np.array(direction, dtype=float)
        t /= np.linalg.norm(t)
        normal = np.cross(t, [0.0, 0.0, 1.0])
        if np.linalg.norm(normal) < 1e-8:
            normal = np.cross(t, [1.0, 0.0, 0.0])
        normal /= np.linalg.norm(normal)
        r = diameter / 2
        area = np.pi * r * r
        self.rod = ea.CosseratRod.straight_rod(
            nodes - 1, np.array(start, dtype=float), t, normal, length, r,
            line_density / area, youngs_modulus=4.0 * bending / (np.pi * r ** 4),
            shear_modulus=4.0 * bending / (np.pi * r ** 4) / 3.0)
        self.rod.shear_matrix[0, 0, :] = shear
        self.rod.shear_matrix[1, 1, :] = shear
        self.rod.shear_matrix[2, 2, :] = stretch
        # The cross-sections' rotational inertia, scaled: their fastest modes, √(E/ρ)·2/Δs, set
        # the explicit step of a thin stiff rod; at low Reynolds number they are far faster
        # than the flow either way.
        self.rod.mass_second_moment_of_inertia[...] *= rotational_inertia
        self.rod.inv_mass_second_moment_of_inertia[...] /= rotational_inertia
        ds = length / (nodes - 1)
        share = np.full(nodes, ds)
        share[[0, -1]] *= 0.5
        self.node_weight = np.pi / 4 * diameter ** 2 * share
        self.ghost_radius = ghost_radius
        self.forces = np.zeros((3, nodes))
        self.torques = np.zeros((3, nodes - 1))
        self.sim = _Simulator()
        self.sim.append(self.rod)
        if hinged:
            self.sim.constrain(self.rod).using(
                ea.GeneralConstraint, constrained_position_idx=(0,),
                constrained_director_idx=(0,),
                translational_constraint_selector=np.array([True, True, True]),
                rotational_constraint_selector=np.array([False, False, False]))
        self.sim.add_forcing_to(self.rod).using(_Held, forces=self.forces, torques=self.torques)
        self.sim.finalize()
        self.stepper = ea.PositionVerlet()
        self.time = 0.0
        self.marker_forces = np.zeros((PER * nodes, 3))

    def nodes(self):
        return self.rod.position_collection.T.copy()

    def frames(self):
        """Each node's ghost offsets (4, n, 3): ±r n₁, ±r n₂ with n₁ the mean of the
        adjacent elements' first director, made normal to the node's tangent, and n₂ = t × n₁
        (all zero without ghosts)."""
        x = self.nodes()
        if self.ghost_radius == 0.0:
            return np.zeros((4, self.n, 3))
        t = np.empty_like(x)
        t[1:-1] = x[2:] - x[:-2]
        t[0], t[-1] = x[1] - x[0], x[-1] - x[-2]
        t /= np.linalg.norm(t, axis=1)[:, None]
        d1 = self.rod.director_collection[0].T
        n1 = np.empty_like(x)
        n1[1:-1] = d1[:-1] + d1[1:]
        n1[0], n1[-1] = d1[0], d1[-1]
        n1 -= (n1 * t).sum(axis=1)[:, None] * t
        n1 /= np.linalg.norm(n1, axis=1)[:, None]
        n2 = np.cross(t, n1)
        r = self.ghost_radius
        return np.array([r * n1, -r * n1, r * n2, -r * n2])

    def markers(self):
        """Node, +n₁, −n₁, +n₂, −n₂ of every node, with their weights."""
        x = self.nodes()
        g = self.frames()
        m = np.concatenate([x[:, None, :], (x[None] + g).transpose(1, 0, 2)], axis=1)
        w = np.repeat(self.node_weight / PER, PER)
        return np.hstack([m.reshape(-1, 3), w[:, None]])

    def node_omega(self):
        """The angular velocity at each node, in the lab frame: the mean of the adjacent
        elements' (PyElastica's omega is in the material frame: ω = Σ ω_i d_i)."""
        q = self.rod.director_collection
        w = np.einsum("ik,ijk->jk", self.rod.omega_collection, q).T
        out = np.empty((self.n, 3))
        out[1:-1] = 0.5 * (w[:-1] + w[1:])
        out[0], out[-1] = w[0], w[-1]
        return out

    def step(self, dt, u=None):
        """One coupling step Δt, sub-stepped; u: the (5N, 3) marker velocities, or None."""
        h = dt / self.substeps
        gravity = self.gravity[:, None] * self.rod.mass[None, :]
        self.marker_forces[:] = 0.0
        # The ghosts' offsets of the step's start, where the markers were placed.
        g = self.frames()
        w = self.node_weight / PER
        if u is not None:
            uu = u.reshape(self.n, PER, 3)
        for _ in range(self.substeps):
            self.forces[:] = gravity
            self.torques[:] = 0.0
            if u is not None:
                v = self.rod.velocity_collection.T
                target = np.empty((self.n, PER, 3))
                target[:, 0] = v
                if self.ghost_radius > 0.0:
                    omega = self.node_omega()
                    for k in range(4):
                        target[:, 1 + k] = v + np.cross(omega, g[k])
                else:
                    target[:, 1:] = v[:, None, :]
                f = (target - uu) / dt
                self.marker_forces += f.reshape(-1, 3)
                self.forces -= (w[:, None] * f.sum(axis=1)).T
                if self.ghost_radius > 0.0:
                    # The couple of the ghosts' forces about their node, −Σ r × w F, half to
                    # each adjacent element (all to an end's one), in the material frame.
                    couple = -w[:, None] * sum(np.cross(g[k], f[:, 1 + k]) for k in range(4))
                    lab = np.zeros((self.n - 1, 3))
                    lab += 0.5 * couple[:-1]
                    lab += 0.5 * couple[1:]
                    lab[0] += 0.5 * couple[0]
                    lab[-1] += 0.5 * couple[-1]
                    self.torques[:] = np.einsum(
                        "ijk,kj->ik", self.rod.director_collection, lab)
            self.time = self.stepper.step(self.sim, self.time, h)
        self.marker_forces /= self.substeps
