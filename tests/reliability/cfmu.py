"""Vendor-style FMI 2.0 co-simulation FMUs from a few lines of C, built in the tests.

Not made by the GridSync exporter, so they can misbehave the way third-party FMUs do: compute
their outputs only in fmi2ExitInitializationMode and fmi2DoStep (as pythonfmu FMUs do), return
NaN, and so on. Every variable is a Real or Integer kept in `m->v[vr]`; the C body gives

    static void on_exit_init(M *m);                  /* fmi2ExitInitializationMode */
    static void on_step(M *m, double t, double h);   /* fmi2DoStep from t to t + h */

and refers to variables as `V(name)` (names with `[`, `]` or `.` are not supported here).
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from harness.cbuild import build

GUID = "{c0ffee00-0000-4000-8000-000000000001}"

TEMPLATE = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>
#define EXPORT __attribute__((visibility("default")))
#define NV %(n)d
typedef struct { double v[NV]; double time; } M;
enum { %(enum)s };
#define V(name) (m->v[vr_##name])
static const double START[NV] = { %(starts)s };
%(body)s
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT void *fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
                             const void *cb, int visible, int logging) {
    if (!guid || strcmp(guid, "%(guid)s") != 0) return NULL;
    M *m = calloc(1, sizeof(M));
    memcpy(m->v, START, sizeof START);
    return m;
}
EXPORT void fmi2FreeInstance(void *c) { free(c); }
EXPORT int fmi2SetDebugLogging(void *c, int on, size_t n, const char *const *cats) { return 0; }
EXPORT int fmi2SetupExperiment(void *c, int tol_defined, double tol, double t0, int stop_defined,
                               double stop) { ((M *)c)->time = t0; return 0; }
EXPORT int fmi2EnterInitializationMode(void *c) { return 0; }
EXPORT int fmi2ExitInitializationMode(void *c) { on_exit_init((M *)c); return 0; }
EXPORT int fmi2Terminate(void *c) { return 0; }
EXPORT int fmi2Reset(void *c) { return 0; }
EXPORT int fmi2GetReal(void *c, const unsigned *vr, size_t n, double *x) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= NV) return 3; x[i] = ((M *)c)->v[vr[i]]; }
    return 0;
}
EXPORT int fmi2SetReal(void *c, const unsigned *vr, size_t n, const double *x) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= NV) return 3; ((M *)c)->v[vr[i]] = x[i]; }
    return 0;
}
EXPORT int fmi2GetInteger(void *c, const unsigned *vr, size_t n, int *x) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= NV) return 3; x[i] = (int)((M *)c)->v[vr[i]]; }
    return 0;
}
EXPORT int fmi2SetInteger(void *c, const unsigned *vr, size_t n, const int *x) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= NV) return 3; ((M *)c)->v[vr[i]] = x[i]; }
    return 0;
}
EXPORT int fmi2GetBoolean(void *c, const unsigned *vr, size_t n, int *x) { return 3; }
EXPORT int fmi2SetBoolean(void *c, const unsigned *vr, size_t n, const int *x) { return 3; }
EXPORT int fmi2DoStep(void *c, double t, double h, int no_prior) {
    M *m = (M *)c;
    on_step(m, t, h);
    m->time = t + h;
    return 0;
}
"""


def c_fmu(path: Path, variables: list[tuple], body: str, *, identifier: str = "vendor",
          guid: str = GUID, md_guid: str | None = None) -> Path:
    """Build `path` from `variables` = (name, causality, start[, type]) and the C `body`.

    Outputs declare no direct feedthrough (pythonfmu-style: computed in the step). `md_guid`
    puts another GUID in the model description than the binary checks (a mismatched FMU).
    """
    names = [v[0] for v in variables]
    src = TEMPLATE % {
        "n": len(variables), "guid": guid, "body": body,
        "enum": ", ".join(f"vr_{n} = {i}" for i, n in enumerate(names)),
        "starts": ", ".join(repr(float(v[2])) for v in variables)}
    lib = build(f"testfmu-{identifier}", {f"{identifier}.c": src})
    rows, outputs = [], []
    for i, spec in enumerate(variables):
        name, causality, start = spec[0], spec[1], spec[2]
        typ = spec[3] if len(spec) > 3 else "Real"
        variability = {"parameter": "fixed", "input": "continuous"}.get(causality, "continuous")
        if typ == "Integer" and causality != "parameter":
            variability = "discrete"
        start_attr = f' start="{start!r}"' if causality in ("parameter", "input") else ""
        if typ == "Integer" and start_attr:
            start_attr = f' start="{int(start)}"'
        rows.append(f'    <ScalarVariable name={quoteattr(name)} valueReference="{i}" '
                    f'causality="{causality}" variability="{variability}">'
                    f"<{typ}{start_attr}/></ScalarVariable>")
        if causality == "output":
            outputs.append(f'      <Unknown index="{i + 1}" dependencies=""/>')
    xml = (f'<?xml version="1.0" encoding="UTF-8"?>\n'
           f'<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" '
           f'guid="{md_guid or guid}" generationTool="a vendor tool" '
           f'variableNamingConvention="flat">\n'
           f'  <CoSimulation modelIdentifier="{identifier}" '
           f'canHandleVariableCommunicationStepSize="true"/>\n'
           "  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n"
           "  <ModelStructure>\n    <Outputs>\n" + "\n".join(outputs) +
           "\n    </Outputs>\n  </ModelStructure>\n</fmiModelDescription>\n")
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.write(lib, f"binaries/linux64/{identifier}.so")
    return path


#: an SRF-PLL converter, pythonfmu style: its outputs are computed in fmi2ExitInitializationMode
#: and at the end of fmi2DoStep only; before that they hold their start values (i = 1 + j0).
#: PLL (DESIGN section 2): w_b dw = kp u_q + x, dx/dt = ki u_q, d delta/dt = w_b dw, integrated
#: with explicit Euler substeps of at most 1 us (an exact steady state stays exact).
CONVERTER_VARIABLES = [
    ("u_re", "input", 1.0), ("u_im", "input", 0.0),
    ("kp", "parameter", 150.0), ("ki", "parameter", 2500.0), ("delta0", "parameter", 0.0),
    ("id_normal", "parameter", 1.0), ("iq_normal", "parameter", 0.0),
    ("id_fault", "parameter", 0.0), ("iq_fault", "parameter", -1.0),
    ("i_re", "output", 1.0), ("i_im", "output", 0.0), ("u_q", "output", 0.0),
    ("f_pll", "output", 50.0), ("delta", "output", 0.0), ("x", "local", 0.0),
]
CONVERTER_BODY = r"""
static void outputs(M *m) {
    double c = cos(V(delta)), s = sin(V(delta));
    V(i_re) = V(id_normal) * c - V(iq_normal) * s;
    V(i_im) = V(id_normal) * s + V(iq_normal) * c;
    V(u_q) = -V(u_re) * s + V(u_im) * c;
    V(f_pll) = 50.0 + (V(kp) * V(u_q) + V(x)) / (2 * 3.14159265358979323846);
}
static void on_exit_init(M *m) { V(delta) = V(delta0); V(x) = 0.0; outputs(m); }
static void on_step(M *m, double t, double h) {
    int n = (int)ceil(h / 1e-6);
    double dt = h / n;
    for (int k = 0; k < n; k++) {
        double s = sin(V(delta)), c = cos(V(delta));
        double uq = -V(u_re) * s + V(u_im) * c;
        double w = V(kp) * uq + V(x);
        V(x) += dt * V(ki) * uq;
        V(delta) += dt * w;
    }
    outputs(m);
}
"""
