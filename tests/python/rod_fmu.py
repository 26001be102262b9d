"""A third-party FMU for the FMU tests (tests/tests/fmu.rs), built at test time with
pythonfmu3 (`python -m pythonfmu3 build -f rod_fmu.py`): the simplest structural model that
exercises the variable convention of docs/fmi.md with arrays, written without the project's
code. A passive rigid rod of 17 nodes (the quickstart's filament, 5 markers a node, all at the
node) translates with the mean fluid velocity at its markers and exerts no force: a tracer.

`ROD_FMU_FAULT=<kind>:<step>` makes DoStep of that step fail, for the fault tests: `false`
(do_step returns False), `raise` (an exception) or `hang` (it sleeps for an hour). The size of
`nodes` is the structural parameter `node_values` (start 51); `ROD_FMU_NODE_VALUES` makes the
FMU report another value for it after initialisation, which a host must refuse.
"""
import os
import time

import numpy as np
from pythonfmu3 import Fmi3Slave, Fmi3Causality, Fmi3Variability, Float64, UInt64, Dimension

N, L = 17, 1.0
START = np.array([0.5, 0.65, 1.0])
T = np.array([1.0, 0.7, 0.0]); T /= np.linalg.norm(T)
W = np.pi / 4 * 0.125 ** 2 * L / (N - 1) / 5


class Rod(Fmi3Slave):
    """A passive rigid rod: it translates with the mean fluid velocity at its markers and
    exerts no force (a tracer), 17 nodes, 5 markers a node at the node."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        s = np.linspace(0.0, L, N)
        self.x = START + s[:, None] * T
        self.u = [0.0] * (3 * 5 * N)
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        # Value reference 1: the number of values of `nodes`.
        self.register_variable(UInt64("node_values", causality=Fmi3Causality.structuralParameter,
                                      variability=Fmi3Variability.fixed, start=3 * N,
                                      getter=lambda: int(os.environ.get("ROD_FMU_NODE_VALUES",
                                                                        3 * N))))
        self.register_variable(Float64("marker-velocities", causality=Fmi3Causality.input,
                                       variability=Fmi3Variability.continuous,
                                       start=[0.0] * (15 * N),
                                       dimensions=[Dimension(start=str(15 * N))],
                                       getter=lambda: list(self.u),
                                       setter=lambda v: setattr(self, "u", list(v))),
                               nested=False)
        self.register_variable(Float64("nodes", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.continuous,
                                       dimensions=[Dimension(valueReference="1")],
                                       getter=lambda: list(self.x.ravel())), nested=False)
        self.register_variable(Float64("marker-forces", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.continuous,
                                       dimensions=[Dimension(start=str(15 * N))],
                                       getter=lambda: [0.0] * (15 * N)), nested=False)
        self.register_variable(Float64("markers", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.continuous,
                                       dimensions=[Dimension(start=str(20 * N))],
                                       getter=self.markers), nested=False)

    def markers(self):
        m = np.repeat(self.x, 5, axis=0)
        return list(np.hstack([m, np.full((len(m), 1), W)]).ravel())

    def do_step(self, current_time, step_size):
        kind, _, step = os.environ.get("ROD_FMU_FAULT", "").partition(":")
        if kind and round(current_time / step_size) == int(step):
            if kind == "false":
                return False
            if kind == "raise":
                raise RuntimeError(f"the rod was asked to fail at step {step}")
            if kind == "hang":
                time.sleep(3600)
        u = np.array(self.u).reshape(-1, 3)
        self.x = self.x + step_size * u.mean(axis=0)
        self.time = current_time + step_size
        return True
