"""Checks an FMU exported by `cosim fmu export` with FMPy (an independent FMI 3.0 host).

    python fmu_check.py FILTER.fmu

Prints one JSON object:
- problems: what fmpy.validation.validate_fmu found (empty when valid);
- simulate: simulate_fmu run standalone, the marker velocities held constant at a uniform
  shear u = (y - 1, 0, 0) evaluated at the initial markers: the rows, and the end-to-end angle
  of the filament at the start and the end;
- closed_loop: FMU3Slave stepped 200 times with the shear evaluated at the markers the FMU
  outputs each step: the time and the angle phi of the end-to-end vector in the x-y plane at
  every step, and the nodes after the last;
- repeat_max_difference: Get state, DoStep, Set state, DoStep: the largest difference of the
  outputs of the two steps (0 when bit for bit), and the same through Serialize/Deserialize;
- moved: how far the nodes moved in the repeated step (so that a step that does nothing
  cannot pass the repeat check).
"""
import json
import math
import shutil
import sys
import tempfile

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu


def angle(nodes):
    p = nodes[-1] - nodes[0]
    return math.atan2(p[1], p[0])


def main(path):
    out = {"problems": validate_fmu(path)}
    md = read_model_description(path)
    var = {v.name: v for v in md.modelVariables}
    size = {n: int(np.prod(v.shape)) if v.shape else 1 for n, v in var.items()}
    dt = float(md.coSimulation.fixedInternalStepSize)
    folder = extract(path)
    try:
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=folder,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="check")
        fmu.instantiate()
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

        def get(name):
            return np.array(fmu.getFloat64([var[name].valueReference], size[name]))

        def shear():
            m = get("markers").reshape(-1, 4)
            u = np.zeros((len(m), 3))
            u[:, 0] = m[:, 1] - 1.0
            return u

        def set_shear():
            fmu.setFloat64([var["marker-velocities"].valueReference], list(shear().ravel()))

        initial = shear()
        t, times, phis = 0.0, [], []
        nodes = get("nodes").reshape(-1, 3)
        times.append(t)
        phis.append(angle(nodes))
        for _ in range(200):
            set_shear()
            fmu.doStep(t, dt)
            t = fmu.getFloat64([var["time"].valueReference], 1)[0]
            times.append(t)
            phis.append(angle(get("nodes").reshape(-1, 3)))
        out["closed_loop"] = {"time": times, "phi": phis, "nodes": list(get("nodes"))}

        outputs = ["marker-forces", "markers", "nodes"] + [
            n for n in var if n.startswith("diagnostics.")]
        set_shear()
        state = fmu.getFMUState()
        before = get("nodes")
        fmu.doStep(t, dt)
        first = {n: get(n) for n in outputs}
        out["moved"] = float(np.max(np.abs(first["nodes"] - before)))
        # Other inputs set after the Get: the restored state brings back the ones before it.
        fmu.setFloat64([var["marker-velocities"].valueReference],
                       [0.5] * size["marker-velocities"])
        fmu.setFMUState(state)
        fmu.doStep(t, dt)
        second = {n: get(n) for n in outputs}
        out["repeat_max_difference"] = max(
            float(np.max(np.abs(first[n] - second[n]))) for n in outputs)
        blob = fmu.serializeFMUState(state)
        fmu.freeFMUState(state)
        restored = fmu.deserializeFMUState(blob)
        fmu.setFMUState(restored)
        fmu.doStep(t, dt)
        third = {n: get(n) for n in outputs}
        out["serialized_max_difference"] = max(
            float(np.max(np.abs(first[n] - third[n]))) for n in outputs)
        out["serialized_bytes"] = len(blob)
        fmu.freeFMUState(restored)
        fmu.terminate()
        fmu.freeInstance()
    finally:
        shutil.rmtree(folder, ignore_errors=True)

    steps = 40
    r = simulate_fmu(path, fmi_type="CoSimulation", stop_time=steps * dt, output_interval=dt,
                     start_values={"marker-velocities": list(initial.ravel())},
                     output=["diagnostics.max_inextensibility_error",
                             "diagnostics.mean_end_to_end"])
    out["simulate"] = {
        "rows": len(r),
        "time_end": float(r["time"][-1]),
        "max_inextensibility_error": float(np.max(r["diagnostics.max_inextensibility_error"][1:])),
        # Every value after the first row (a diagnostic is NaN until the first step).
        "finite": all(bool(np.all(np.isfinite(r[n][1:]))) for n in r.dtype.names),
    }
    # With the start values of the model description alone (every input element's start).
    d = simulate_fmu(path, fmi_type="CoSimulation", stop_time=steps * dt, output_interval=dt,
                     output=["diagnostics.mean_end_to_end"])
    out["simulate_defaults"] = {"rows": len(d), "finite": bool(np.all(np.isfinite(
        d["diagnostics.mean_end_to_end"][1:])))}
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
