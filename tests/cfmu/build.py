"""Builds the small C test FMUs of tests/cfmu (probe.c, spring_mass.c) into .fmu archives with
the system C compiler: what the tests and the bench need that our models lack (aliases, discrete
inputs, discarded steps, a missing function, a stiff coupling split across two FMUs).

    build_fmu("Probe", out_dir)                       -> out_dir/Probe.fmu
    build_fmu("Probe", out_dir, omit=["fmi2DeSerializeFMUstate"], name="ProbeNoDeserialize")
"""
import pathlib
import subprocess
import uuid
import zipfile

HERE = pathlib.Path(__file__).resolve().parent

# name, type, value reference, causality, variability, start (None: calculated)
VARIABLES = {
    "Probe": ("probe.c", True, [
        ("x", "Real", 0, "output", "continuous", 0.0),
        ("x_alias", "Real", 0, "output", "continuous", 0.0),
        ("der(x)", "Real", 1, "local", "continuous", None),
        ("u", "Real", 2, "input", "continuous", 0.0),
        ("h_max", "Real", 3, "parameter", "fixed", 0.0),
        ("n_in", "Integer", 0, "input", "discrete", 0),
        ("n_out", "Integer", 1, "output", "discrete", None),
        ("restored", "Integer", 2, "output", "discrete", None),
        ("steps", "Integer", 3, "output", "discrete", None),
        ("b_in", "Boolean", 0, "input", "discrete", "false"),
        ("b_out", "Boolean", 1, "output", "discrete", None),
    ]),
    "SpringMass": ("spring_mass.c", True, [
        ("z", "Real", 0, "output", "continuous", None),
        ("v", "Real", 1, "output", "continuous", None),
        ("z_other", "Real", 2, "input", "continuous", 0.0),
        ("v_other", "Real", 3, "input", "continuous", 0.0),
        ("M", "Real", 4, "parameter", "fixed", 1.0),
        ("k_w", "Real", 5, "parameter", "fixed", 10.0),
        ("d_w", "Real", 6, "parameter", "fixed", 0.0),
        ("k_c", "Real", 7, "parameter", "fixed", 1e4),
        ("d_c", "Real", 8, "parameter", "fixed", 10.0),
        ("z0", "Real", 9, "parameter", "fixed", 0.0),
        ("v0", "Real", 10, "parameter", "fixed", 0.0),
        ("a", "Real", 11, "local", "continuous", None),
        ("restored", "Integer", 0, "output", "discrete", None),
    ]),
}
# The states and their derivatives (1-based indices into the variable list).
STATES = {"Probe": [(1, 3)], "SpringMass": [(1, 2), (2, 12)]}


def model_description(model, identifier, can_get_set_state):
    _, _, variables = VARIABLES[model]
    flag = "true" if can_get_set_state else "false"
    caps = f'modelIdentifier="{identifier}" canGetAndSetFMUstate="{flag}"'
    rows = []
    for name, kind, vr, causality, variability, start in variables:
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}"'
        if start is None:
            if causality == "output":
                attrs += ' initial="calculated"'
            inner = f"<{kind}/>"
        else:
            if causality == "output":
                attrs += ' initial="exact"'
            inner = f'<{kind} start="{start}"/>'
        if name == "der(x)":
            inner = '<Real derivative="1"/>'
        if model == "SpringMass" and name == "v":
            inner = '<Real derivative="1"/>'
        if model == "SpringMass" and name == "a":
            inner = '<Real derivative="2"/>'
        rows.append(f"    <ScalarVariable {attrs}>{inner}</ScalarVariable>")
    outputs = [i + 1 for i, v in enumerate(variables) if v[3] == "output"]
    derivatives = [d for _, d in STATES[model]]
    states = [x for x, _ in STATES[model]]
    initial = sorted({i for i in outputs + derivatives + states if variables[i - 1][5] is None})
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{{{uuid.uuid4()}}}" '
        'numberOfEventIndicators="0">',
        f"  <ModelExchange {caps}/>",
        f"  <CoSimulation {caps} canHandleVariableCommunicationStepSize=\"true\"/>",
        "  <ModelVariables>",
        *rows,
        "  </ModelVariables>",
        "  <ModelStructure>",
        "    <Outputs>" + "".join(f'<Unknown index="{i}" dependencies=""/>'
                                  if variables[i - 1][0] not in ("n_out", "b_out")
                                  else f'<Unknown index="{i}"/>' for i in outputs) + "</Outputs>",
        "    <Derivatives>" + "".join(f'<Unknown index="{d}"/>' for d in derivatives) + "</Derivatives>",
        "    <InitialUnknowns>" + "".join(f'<Unknown index="{i}"/>' for i in initial) + "</InitialUnknowns>",
        "  </ModelStructure>",
        "</fmiModelDescription>",
        "",
    ])


def build_fmu(model, out_dir, name=None, omit=(), can_get_set_state=True):
    """Compiles tests/cfmu/<model>.c into out_dir/<name>.fmu; `omit` leaves functions out."""
    source, _, _ = VARIABLES[model]
    identifier = name or model
    out_dir = pathlib.Path(out_dir)
    work = out_dir / f"{identifier}.build"
    binary = work / "binaries" / "linux64" / f"{identifier}.so"
    binary.parent.mkdir(parents=True, exist_ok=True)
    defines = [f"-DOMIT_{f.removeprefix('fmi2').upper()}" for f in omit]
    subprocess.run(["cc", "-shared", "-fPIC", "-O1", "-fvisibility=hidden", *defines,
                    "-o", str(binary), str(HERE / source), "-lm"], check=True)
    xml = model_description(model, identifier, can_get_set_state)
    fmu = out_dir / f"{identifier}.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", xml)
        z.write(binary, f"binaries/linux64/{identifier}.so")
    return fmu
