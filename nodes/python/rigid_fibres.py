"""A filament node written in Python: force-free, torque-free rigid fibres of zero inertia
(the Stokes limit of a neutrally buoyant rigid fibre), coupled to the fluid through the same
markers as the Rust nodes (the node and four ghosts at ±r n₁, ±r n₂, weights (π/4) d² Δs / 5)
and the same protocol (cosim_node.py, docs/ports.md). The template for an external structural
code: `cosim run` starts it for a scene with

    [filaments]
    command = ["python3", "path/to/nodes/python/rigid_fibres.py"]

and `cosim conform -- python3 nodes/python/rigid_fibres.py` checks it.

The model. A fibre moves with the rigid motion that fits the fluid's marker velocities V best
(weighted least squares over its markers, the rotation normal to its axis; each node's
cross-section spins freely with the flow as in the Rust models): the force- and torque-free
motion of a body with no inertia. The marker forces F drive the fluid towards the fibre: the
one-shot direct forcing F = P(U − V)/Δt with the explicit coupling; with the implicit one a
fixed point on F (multi-direct forcing), F ← F + P(U − V)/τ with τ = Δt/(1 + Δt/(Re Δx²)) (the
Rust nodes' gain) until the fluid's velocity at the markers is the fibre's, P the projection on
each node's rigid cross-section motions (the part of a marker field a fibre can resist). Each
correction has no net force or torque (U is the least-squares fit of V), so neither has F.

Explicit placements only ([[filaments.placement]]); neutrally buoyant, no sub-steps, no
interactions, no thickness rule (the grid's), no gravity: refused by name otherwise.
"""

import io
import math
import sys

import numpy as np

import cosim_node

GHOSTS = 4
PER_NODE = GHOSTS + 1
DIAGNOSTICS = [
    "max_inextensibility_error",
    "curvature_integral",
    "mean_end_to_end",
    "mean_orientation_deg",
    "filament_stress_xy",
    "filament_stress_yx",
    "filament_stress_xx",
    "filament_stress_yy",
    "filament_stress_zz",
    "fluid_force_x",
    "fluid_force_y",
    "fluid_force_z",
]
STATE_TAG = b"python-rigid-fibres/1\n"


def normals(t):
    """Two unit normals completing the unit vector t to a right-handed frame."""
    axis = np.zeros(3)
    axis[np.argmin(np.abs(t))] = 1.0
    n1 = np.cross(t, axis)
    n1 /= np.linalg.norm(n1)
    return n1, np.cross(t, n1)


def refuse(field, value, why):
    raise ValueError(f"{field} = {value!r}: {why}")


class RigidFibres(cosim_node.Model):
    def __init__(self, scene):
        fluid = scene.get("fluid")
        fs = scene.get("filaments")
        if fluid is None or fs is None:
            refuse("[fluid]", None, "this node needs a fluid and filaments")
        for key, allowed in [("interactions", None), ("suspension", None)]:
            if fs.get(key) is not allowed:
                refuse(f"filaments.{key}", fs.get(key), "not modelled by this template node")
        if fs.get("thickness", "grid") != "grid":
            refuse("filaments.thickness", fs["thickness"], "this node has the grid's thickness")
        if any(fs.get("gravity", [0.0, 0.0, 0.0])):
            refuse("filaments.gravity", fs["gravity"], "a force-free fibre has no weight")
        if fs.get("model") != "neutrally-buoyant":
            refuse("filaments.model", fs.get("model"), "this node's fibres have no inertia: "
                   "\"neutrally-buoyant\" only")
        if int(fs.get("substeps", 1)) != 1:
            refuse("filaments.substeps", fs["substeps"], "this node takes no sub-steps: 1 only")
        if fs.get("ends", ["free", "free"]) != ["free", "free"]:
            refuse("filaments.ends", fs["ends"], "a rigid fibre has free ends")
        if not fs.get("placement"):
            refuse("filaments.placement", [], "give [[filaments.placement]] entries")
        self.nodes = int(fs["nodes"])
        self.length = float(fs["length"])
        self.dt = float(scene["run"]["dt"])
        cells, size = fluid["cells"], fluid["size"]
        dx = size[0] / cells[0]
        self.re = float(fluid["reynolds"])
        self.radius = float(fs.get("ghost_radius", 1.0)) * dx
        d = float(fs["diameter"])
        self.weight_per_length = math.pi / 4 * d * d
        self.volume = size[0] * size[1] * size[2]
        coupling = scene.get("coupling", {})
        self.implicit = coupling.get("scheme", "implicit") == "implicit"
        self.gain = 1.0 + self.dt / (self.re * dx * dx) if self.implicit else 1.0
        frame = fluid.get("frame_velocity", [0.0, 0.0])
        velocity = np.array(fs.get("initial_velocity", [0.0, 0.0, 0.0]), dtype=float)
        scale = max(abs(fluid.get("shear_rate", 0.0)) * size[1] / 2 + math.hypot(*frame),
                    float(np.linalg.norm(velocity)))
        self.scale = scale if scale > 0 else 1.0
        n = self.nodes
        ds = self.length / (n - 1)
        self.arms = (np.arange(n) - 0.5 * (n - 1)) * ds
        self.shares = np.full(n, ds)
        self.shares[[0, -1]] = 0.5 * ds
        self.centre, self.axis = [], []
        for p in fs["placement"]:
            e = np.array(p["direction"], dtype=float)
            e /= np.linalg.norm(e)
            self.centre.append(np.array(p["start"], dtype=float) + 0.5 * self.length * e)
            self.axis.append(e)
        self.centre, self.axis = np.array(self.centre), np.array(self.axis)
        self.count = len(self.centre) * n * PER_NODE
        # The committed forcing (the warm start), this step's iterate, the step's start.
        self.force = np.zeros((self.count, 3))
        self.iterate = self.force.copy()
        self.history = []
        self.held_motion = None
        self.start = None

    # Geometry.
    def node_positions(self, centre, axis):
        return centre[:, None, :] + self.arms[None, :, None] * axis[:, None, :]

    def frames(self, axis):
        """Per fibre, the ghost offsets r_g (4 × 3) of its nodes (the axis is every node's
        tangent)."""
        out = np.zeros((len(axis), GHOSTS, 3))
        for f, e in enumerate(axis):
            n1, n2 = normals(e)
            out[f] = self.radius * np.array([n1, -n1, n2, -n2])
        return out

    def markers(self, centre, axis):
        x = self.node_positions(centre, axis)
        g = self.frames(axis)
        m = np.empty((len(centre), self.nodes, PER_NODE, 3))
        m[:, :, 0] = x
        m[:, :, 1:] = x[:, :, None, :] + g[:, None, :, :]
        w = np.repeat(self.weight_per_length * self.shares / PER_NODE, PER_NODE)
        return m.reshape(-1, 3), np.tile(w, len(centre))

    # The rigid cross-section projection of a marker field (interfaces: MarkerLayout::reduce).
    def project(self, axis, a):
        """P a: per node, the mean ā and the rotation ω of the cross-section that fit `a` best
        (ω = s⊥/(2r²) + t (t·s)/(4r²), s = Σ_g r_g × a_g), and ā + ω × r_g on the markers."""
        g = self.frames(axis)
        a = a.reshape(len(axis), self.nodes, PER_NODE, 3)
        mean = a.mean(axis=2)
        s = np.cross(g[:, None, :, :], a[:, :, 1:]).sum(axis=2)
        t = axis[:, None, :]
        along = (s * t).sum(axis=-1, keepdims=True)
        r2 = self.radius ** 2
        omega = (s - along * t) / (2 * r2) + along * t / (4 * r2)
        out = np.empty_like(a)
        out[:, :, 0] = mean
        out[:, :, 1:] = mean[:, :, None, :] + np.cross(omega[:, :, None, :], g[:, None, :, :])
        return out.reshape(-1, 3), mean, omega

    def offsets(self, axis):
        """Each marker's offset from its fibre's centre (ρ) and from its node (r_g, 0 for the
        node itself), shaped (fibres, nodes, markers, 3)."""
        r = np.zeros((len(axis), 1, PER_NODE, 3))
        r[:, 0, 1:] = self.frames(axis)
        rho = self.arms[None, :, None, None] * axis[:, None, None, :] + r
        return rho, r

    def spin(self, axis, v):
        """The free spin of each node's cross-section in the marker velocities v,
        t (t·s)/(4r²) with s = Σ_g r_g × v_g, as velocities at the markers."""
        _, r = self.offsets(axis)
        v = v.reshape(len(axis), self.nodes, PER_NODE, 3)
        s = np.cross(r[:, :, 1:], v[:, :, 1:]).sum(axis=2)
        t = axis[:, None, :]
        spin = (s * t).sum(axis=-1, keepdims=True) * t / (4 * self.radius ** 2)
        return np.cross(spin[:, :, None, :], r)

    def fit(self, axis, v):
        """The rigid motion (U, Ω normal to the axis) of each fibre closest to the marker
        velocities v less their free spin (weights: each marker's share of length), and the
        marker velocities of that motion with the free spin."""
        rho, _ = self.offsets(axis)
        spin = self.spin(axis, v)
        b = v.reshape(spin.shape) - spin
        wts = np.repeat(self.shares / PER_NODE, PER_NODE)
        u_all, w_all = [], []
        for f, e in enumerate(axis):
            n1, n2 = normals(e)
            r = rho[f].reshape(-1, 3)
            # Columns: U (3), then Ω = a n₁ + b n₂, whose velocity at ρ is Ω × ρ.
            jac = np.zeros((len(r), 3, 5))
            jac[:, :, :3] = np.eye(3)
            jac[:, :, 3] = np.cross(n1, r)
            jac[:, :, 4] = np.cross(n2, r)
            a_mat = np.einsum("m,mik,mil->kl", wts, jac, jac)
            rhs = np.einsum("m,mik,mi->k", wts, jac, b[f].reshape(-1, 3))
            y = np.linalg.solve(a_mat, rhs)
            u_all.append(y[:3])
            w_all.append(y[3] * n1 + y[4] * n2)
        u, w = np.array(u_all), np.array(w_all)
        return u, w, self.velocities(axis, u, w) + spin.reshape(-1, 3)

    def velocities(self, axis, u, w):
        """U + Ω × ρ at every marker."""
        rho, _ = self.offsets(axis)
        return (u[:, None, None, :] + np.cross(w[:, None, None, :], rho)).reshape(-1, 3)

    # The protocol's model.
    def description(self):
        m, n = self.count, len(self.centre) * self.nodes
        port = cosim_node.port
        return {
            "name": "filaments",
            "model": "python: force-free rigid fibres of zero inertia (nodes/python)",
            "ports": [
                port("nodes", "Output", "Vec3", n, "L", True),
                port("marker-velocities", "Input", "Vec3", m, "U", False),
                port("marker-forces", "Output", "Vec3", m, "U/T (direct forcing)", False),
                port("markers", "Output", "Marker", m, "L, L³", True),
            ],
            "capabilities": {"can_substep": False, "can_roll_back": True,
                             "can_iterate": True, "measures_convergence": True},
            "diagnostics": DIAGNOSTICS,
        }

    def initialise(self, inputs):
        pass

    def outputs(self, centre, axis):
        x, w = self.markers(centre, axis)
        return {
            "nodes": self.node_positions(centre, axis).reshape(-1, 3),
            "markers": np.column_stack([x, w]),
        }

    def initial_outputs(self):
        return self.outputs(self.centre, self.axis)

    def keep_step_start(self):
        self.start = (self.centre.copy(), self.axis.copy())

    def return_to_step_start(self):
        if self.start is None:
            raise cosim_node.ProtocolError("asked to repeat a step whose start was not kept")
        self.centre, self.axis = self.start[0].copy(), self.start[1].copy()

    def slip(self, v):
        """P(fit(v) − v): the departure of the marker velocities v from the rigid motion of
        each fibre that fits them (with the free spin), per node's cross-section, on the
        markers; and the fit (U, Ω)."""
        u, w, target = self.fit(self.axis, v)
        return self.project(self.axis, target - v)[0], u, w

    def step(self, dt, inputs, iteration):
        tau = dt / self.gain
        x_start, w_start = self.markers(self.centre, self.axis)
        if iteration == 0:
            v = inputs["marker-velocities"]
            slip, u, w = self.slip(v)
            # The one-shot forcing, or the start of the fixed point on F,
            # H(F) = F + P(fit(V) − V)/τ with V the fluid's answer to F, warm from the last
            # step's F less its rigid part: F was free of force and torque about the markers
            # where it acted, not about this step's, turned since (carried over whole, its
            # stresslet would turn the fibre, measured: twice Jeffery's rate).
            if self.implicit:
                _, _, rigid = self.fit(self.axis, self.force)
                force = self.force - rigid + slip / tau
            else:
                force = slip / tau
            self.history = []
        else:
            # IQN-ILS over this step's iterations (as the Rust nodes): the least-squares
            # combination of the past residual differences that cancels the last residual.
            (x, h), past = self.history[-1], self.history[:-1]
            r = h - x
            if past:
                dr = np.column_stack([r - (hj - xj) for xj, hj in past])
                dh = np.column_stack([h - hj for _, hj in past])
                # Truncated least squares (a filter on nearly dependent columns, as the Rust
                # nodes' QR filter): singular values below 1e-3 of the largest are dropped.
                alpha, *_ = np.linalg.lstsq(dr, -r, rcond=1e-3)
                force = (h + dh @ alpha).reshape(-1, 3)
            else:
                force = h.reshape(-1, 3)
            u, w = self.held_motion
        self.iterate = force
        # Advance: the centre with U, the axis turned by Ω dt (Rodrigues).
        centre = self.centre + dt * u
        axis = np.empty_like(self.axis)
        for f, (e, om) in enumerate(zip(self.axis, w)):
            angle = np.linalg.norm(om) * dt
            if angle == 0.0:
                axis[f] = e
                continue
            k = om / np.linalg.norm(om)
            turned = (e * math.cos(angle) + np.cross(k, e) * math.sin(angle)
                      + k * np.dot(k, e) * (1 - math.cos(angle)))
            axis[f] = turned / np.linalg.norm(turned)
        self.centre, self.axis = centre, axis
        out = self.outputs(centre, axis)
        out["marker-forces"] = force
        return out, self.diagnostics(x_start, w_start, force)

    def converge(self, inputs):
        """The measure of the iteration just taken: the fluid's answer V to its forces, less
        the rigid motion of each fibre that fits V, per node's cross-section (translation and
        r ω), rms over the nodes against the velocity scale; and H(F) for the next iterate.
        The fibre moves with the fit (U, Ω) in the iteration that follows."""
        v = inputs["marker-velocities"]
        slip, u, w = self.slip(v)
        tau = self.dt / self.gain
        self.history.append((self.iterate.reshape(-1), (self.iterate + slip / tau).reshape(-1)))
        self.held_motion = (u, w)
        _, mean, omega = self.project(self.axis, slip)
        per_node = np.concatenate([mean, omega * self.radius], axis=-1).reshape(-1, 6)
        absolute = math.sqrt((per_node ** 2).sum(axis=1).mean())
        flow = self.project(self.axis, v)[1].reshape(-1, 3)
        scale = max(self.scale, math.sqrt((flow ** 2).sum(axis=1).mean()))
        residual = absolute / scale if np.isfinite(v).all() else float("nan")
        # The iterate measured is the step's, should it be committed.
        self.force = self.iterate
        return residual, absolute, max(len(self.history) - 1, 0)

    def diagnostics(self, x, w, force):
        n = self.nodes
        nodes = self.node_positions(self.centre, self.axis)
        seg = np.linalg.norm(np.diff(nodes, axis=1), axis=-1)
        ds = self.length / (n - 1)
        inext = float(np.abs(seg ** 2 / ds ** 2 - 1).max())
        d = np.diff(nodes, axis=1)
        curvature = float((np.diff(d, axis=1) ** 2).sum() / ds ** 3)
        e2e = nodes[:, -1] - nodes[:, 0]
        lengths = np.linalg.norm(e2e, axis=-1)
        angles = np.degrees(np.arctan2(e2e[:, 1], e2e[:, 0]))
        angles = np.where(angles > 90, angles - 180, np.where(angles <= -90, angles + 180, angles))
        per = n * PER_NODE
        stress = np.zeros((3, 3))
        for f in range(len(self.centre)):
            xs, ws, fs = x[f * per:(f + 1) * per], w[f * per:(f + 1) * per], \
                force[f * per:(f + 1) * per]
            centre = (ws[:, None] * xs).sum(axis=0) / ws.sum()
            stress -= np.einsum("k,ki,kj->ij", ws, fs, xs - centre)
        stress /= self.volume
        on = -(w[:, None] * force).sum(axis=0)
        return [inext, curvature, float(lengths.mean()), float(angles.mean()),
                stress[0, 1], stress[1, 0], stress[0, 0], stress[1, 1], stress[2, 2],
                on[0], on[1], on[2]]

    def get_state(self):
        buf = io.BytesIO()
        np.savez(buf, centre=self.centre, axis=self.axis, force=self.force)
        return STATE_TAG + buf.getvalue()

    def set_state(self, state):
        if not state.startswith(STATE_TAG):
            raise cosim_node.ProtocolError("not a state of this node")
        z = np.load(io.BytesIO(state[len(STATE_TAG):]))
        for k, have in [("centre", self.centre), ("axis", self.axis), ("force", self.force)]:
            if z[k].shape != have.shape:
                raise cosim_node.ProtocolError(f"state's {k} is {z[k].shape}, not {have.shape}")
        self.centre, self.axis, self.force = z["centre"], z["axis"], z["force"]
        self.iterate = self.force.copy()


if __name__ == "__main__":
    sys.exit(cosim_node.serve("filaments", RigidFibres))
