"""Two masses joined by a stiff spring, each in its own CoSimulation FMU (SpringMass): the
scenario, and the closed form the test (tests/test_mixed.py) and the bench (W7) compare with.

With equal masses M, wall springs k_w and dampers d_w, the coupling spring k_c and damper d_c,
the mean c = (z1 + z2) / 2 and the stretch r = z2 - z1 decouple:
    c'' = -(k_w / M) c - (d_w / M) c'            (the slow mode)
    r'' = -((k_w + 2 k_c) / M) r - ((d_w + 2 d_c) / M) r'   (the stiff one)
both damped oscillators from rest (z1(0) = Z1, z2(0) = Z2).
"""
import csv

import numpy as np

PARAMETERS = {"M": 1.0, "k_w": 10.0, "d_w": 4.0, "k_c": 1e4, "d_c": 20.0}
Z1, Z2 = 1.0, 1.1
STOP = 10.0


def oscillator(t, w2, c, x0, v0):
    """x'' + c x' + w2 x = 0 (under-damped) from x0, v0."""
    a = -c / 2
    wd = np.sqrt(w2 - a * a)
    return np.exp(a * t) * (x0 * np.cos(wd * t) + (v0 - a * x0) / wd * np.sin(wd * t))


def exact(t):
    p = PARAMETERS
    c = oscillator(t, p["k_w"] / p["M"], p["d_w"] / p["M"], (Z1 + Z2) / 2, 0.0)
    r = oscillator(t, (p["k_w"] + 2 * p["k_c"]) / p["M"], (p["d_w"] + 2 * p["d_c"]) / p["M"],
                   Z2 - Z1, 0.0)
    return c - r / 2, c + r / 2


def scenario(fmu, csv_path, master, step, tolerance=None, max_step=None, stop=STOP):
    """The scenario file text (m1.z, m2.z recorded into csv_path)."""
    params = ", ".join(f"{k} = {v!r}" for k, v in PARAMETERS.items())
    lines = [f"stop_time = {stop!r}", f"step = {step!r}", f'master = "{master}"']
    if tolerance is not None:
        lines.append(f"tolerance = {tolerance!r}")
    if max_step is not None:
        lines.append(f"max_step = {max_step!r}")
    lines += [
        'connections = ["m1.z -> m2.z_other", "m1.v -> m2.v_other", '
        '"m2.z -> m1.z_other", "m2.v -> m1.v_other"]',
        'record = ["m1.z", "m2.z"]',
        "[output]", f'csv = "{csv_path}"',
    ]
    for name, z0 in (("m1", Z1), ("m2", Z2)):
        lines += ["[[instance]]", f'name = "{name}"', f'fmu = "{fmu}"', 'interface = "cs"',
                  f"parameters = {{ {params}, z0 = {z0!r} }}"]
    return "\n".join(lines) + "\n"


def max_error(csv_path):
    """Max |z - z_exact| of both masses over the samples of the runner's CSV."""
    with open(csv_path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    data = np.array([[float(x) for x in row] for row in rows[1:]])
    t = data[:, 0]
    z1, z2 = exact(t)
    return max(np.abs(data[:, header.index("m1.z")] - z1).max(),
               np.abs(data[:, header.index("m2.z")] - z2).max())


def steps_of(stderr):
    """(communication steps, rejected) from `runner -v`'s statistics line."""
    import re
    m = re.search(r"(\d+) communication steps \((\d+) rejected", stderr)
    return int(m.group(1)), int(m.group(2))
