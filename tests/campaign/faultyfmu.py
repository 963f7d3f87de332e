"""A tiny hand-written FMI 2.0 co-simulation converter FMU in C that can fail on purpose.

It is a current source in a fixed frame (angle `delta0`, the PLL does not move): enough for the
master's steady-state initialization (`u_q` against `delta0`) and for the verdicts (`f_pll`,
`u_q`, `delta`). Parameter `fail_mode` chooses what `fmi2DoStep` does once the time reaches
`fail_at`: 0 nothing, 1 return fmi2Error (with a logged message), 2 write through a null
pointer (a segfault that kills the process hosting the FMU), 3 sleep 0.2 s per step (slow), 4 sleep an hour in one step (hung).
"""
from __future__ import annotations

import zipfile
from pathlib import Path

from harness.cbuild import build

IDENTIFIER = "faulty"
GUID = "{8c4e810f-3df3-4a00-8276-176fa3c76a10}"
REALS = ["kp", "ki", "delta0", "x0", "f_nom", "id_normal", "iq_normal", "id_fault", "iq_fault",
         "fail_at"]
INTEGERS = ["sync_method", "fail_mode"]
INPUTS = ["u_re", "u_im"]
OUTPUTS = ["i_re", "i_im", "f_pll", "u_q", "delta"]

C_SOURCE = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <time.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char* fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define NR 17      /* reals: 10 parameters, 2 inputs, 5 outputs (value references 0..16) */
#define NI 2       /* integers: value references 0..1 */

typedef struct { double r[NR]; int i[NI]; double t; fmi2CallbackFunctions cb; char name[64]; } M;

enum { KP, KI, DELTA0, X0, FNOM, IDN, IQN, IDF, IQF, FAIL_AT, URE, UIM, IRE, IIM, FPLL, UQ, DELTA };
enum { SYNC, FAIL_MODE };

static void outputs(M* m) {
    double d = m->r[DELTA0];
    m->r[IRE] = m->r[IDN] * cos(d) - m->r[IQN] * sin(d);
    m->r[IIM] = m->r[IDN] * sin(d) + m->r[IQN] * cos(d);
    m->r[UQ] = -m->r[URE] * sin(d) + m->r[UIM] * cos(d);
    m->r[FPLL] = m->r[FNOM];
    m->r[DELTA] = d;
}

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, int type, fmi2String guid, fmi2String loc,
                                     const fmi2CallbackFunctions* cb, fmi2Boolean vis, fmi2Boolean log) {
    M* m = calloc(1, sizeof(M));
    m->cb = *cb;
    strncpy(m->name, name, sizeof(m->name) - 1);
    m->r[KP] = 150; m->r[KI] = 2500; m->r[FNOM] = 50; m->r[IDN] = 1; m->r[IDF] = 0; m->r[IQF] = -1;
    m->r[FAIL_AT] = 1e30; m->r[URE] = 1;
    outputs(m);
    return m;
}
EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol, fmi2Real t0,
                                      fmi2Boolean stop_on, fmi2Real stop) { ((M*)c)->t = t0; return fmi2OK; }
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    M* m = c; outputs(m);
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NR) return fmi2Error; v[k] = m->r[vr[k]]; }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    M* m = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NR) return fmi2Error; m->r[vr[k]] = v[k]; }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    M* m = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NI) return fmi2Error; v[k] = m->i[vr[k]]; }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    M* m = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NI) return fmi2Error; m->i[vr[k]] = v[k]; }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean discard) {
    M* m = c;
    if (t + h >= m->r[FAIL_AT]) {
        if (m->i[FAIL_MODE] == 1) {
            m->cb.logger(m->cb.componentEnvironment, m->name, fmi2Error, "logError",
                         "deliberate failure at t = %g s", t);
            return fmi2Error;
        }
        if (m->i[FAIL_MODE] == 2) {
            volatile int* nowhere = NULL;
            *nowhere = 1;                       /* the crash the worker must survive */
        }
        if (m->i[FAIL_MODE] == 4) {
            struct timespec forever = {3600, 0};      /* hangs inside one call */
            nanosleep(&forever, NULL);
        }
        if (m->i[FAIL_MODE] == 3) {
            struct timespec pause = {0, 200000000};   /* 0.2 s per step: a case that hangs */
            nanosleep(&pause, NULL);
        }
    }
    m->t = t + h;
    return fmi2OK;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
"""


def _model_description() -> str:
    rows, index = [], 0
    outputs = []
    for vr, name in enumerate(REALS):
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" causality="parameter" '
                    f'variability="fixed"><Real start="0"/></ScalarVariable>')
    for k, name in enumerate(INPUTS):
        rows.append(f'<ScalarVariable name="{name}" valueReference="{len(REALS) + k}" '
                    f'causality="input"><Real start="{1 if k == 0 else 0}"/></ScalarVariable>')
    for k, name in enumerate(OUTPUTS):
        rows.append(f'<ScalarVariable name="{name}" valueReference="{len(REALS) + 2 + k}" '
                    f'causality="output"><Real/></ScalarVariable>')
    for vr, name in enumerate(INTEGERS):
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" causality="parameter" '
                    f'variability="fixed"><Integer start="0"/></ScalarVariable>')
    first_input = len(REALS) + 1
    for k, name in enumerate(OUTPUTS):
        index = len(REALS) + len(INPUTS) + k + 1
        deps = f"{first_input} {first_input + 1}" if name == "u_q" else ""
        outputs.append(f'<Unknown index="{index}" dependencies="{deps}"/>')
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiModelDescription fmiVersion="2.0" modelName="{IDENTIFIER}" guid="{GUID}" '
            'variableNamingConvention="structured">\n'
            f'<CoSimulation modelIdentifier="{IDENTIFIER}"/>\n<ModelVariables>\n'
            + "\n".join(rows) + "\n</ModelVariables>\n<ModelStructure>\n<Outputs>\n"
            + "\n".join(outputs) + "\n</Outputs>\n</ModelStructure>\n</fmiModelDescription>\n")


def faulty_fmu(path: Path) -> Path:
    """Compile the converter and zip it with its model description into `path`."""
    binary = build("test-faulty-converter", {"faulty.c": C_SOURCE})
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", _model_description())
        zf.write(binary, f"binaries/linux64/{IDENTIFIER}.so")
    return path
