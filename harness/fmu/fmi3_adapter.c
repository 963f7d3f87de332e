/* An FMI 3.0 co-simulation FMU seen through the FMI 2.0 co-simulation functions.
 *
 * The master (its Python and its native executor alike) calls FMI 2.0 function pointers. For an
 * FMI 3.0 FMU, harness.fmu.fmi3 places a private copy of this library beside the FMU's binary,
 * with the binary's path in "<copy>.target"; the copy loads that binary on first use and maps
 * every FMI 2.0 call onto its FMI 3.0 counterpart. Each copy is its own shared object, so its
 * function table belongs to one FMU; instances of that FMU share it.
 *
 * Mapping (FMI 3.0 standard, sections 2 and 4):
 *   fmi2Instantiate            fmi3InstantiateCoSimulation, no event mode, no early return, no
 *                              intermediate update; the resource URI becomes a path ending in '/'
 *   fmi2SetupExperiment        kept, passed to fmi3EnterInitializationMode
 *   fmi2Get/SetReal            fmi3Get/SetFloat64 (scalars: nValues = nvr)
 *   fmi2Get/SetInteger         fmi3Get/SetInt32
 *   fmi2Get/SetBoolean         fmi3Get/SetBoolean (int <-> bool)
 *   fmi2GetRealOutputDerivatives  fmi3GetOutputDerivatives
 *   fmi2SetRealInputDerivatives   fmi2Error: FMI 3.0 co-simulation has no input derivatives
 *   fmi2DoStep                 fmi3DoStep; an event or early return the master did not ask for,
 *                              or terminateSimulation, is an error with the FMU's reason
 *   fmi2Get/Set/FreeFMUstate   fmi3Get/Set/FreeFMUState
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

/* ---- FMI 2.0 types (the side the master sees) ---- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ---- FMI 3.0 types (the FMU's side) ---- */
typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef int32_t fmi3Int32;
typedef bool fmi3Boolean;
typedef const char *fmi3String;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean *,
                                               fmi3Float64 *);

typedef struct {
    fmi3Instance (*InstantiateCoSimulation)(fmi3String, fmi3String, fmi3String, fmi3Boolean,
                                            fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                            const fmi3ValueReference[], size_t,
                                            fmi3InstanceEnvironment, fmi3LogMessageCallback,
                                            fmi3IntermediateUpdateCallback);
    void (*FreeInstance)(fmi3Instance);
    fmi3Status (*SetDebugLogging)(fmi3Instance, fmi3Boolean, size_t, const fmi3String[]);
    fmi3Status (*EnterInitializationMode)(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64,
                                          fmi3Boolean, fmi3Float64);
    fmi3Status (*ExitInitializationMode)(fmi3Instance);
    fmi3Status (*Terminate)(fmi3Instance);
    fmi3Status (*Reset)(fmi3Instance);
    fmi3Status (*GetFloat64)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Float64[], size_t);
    fmi3Status (*SetFloat64)(fmi3Instance, const fmi3ValueReference[], size_t, const fmi3Float64[],
                             size_t);
    fmi3Status (*GetInt32)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Int32[], size_t);
    fmi3Status (*SetInt32)(fmi3Instance, const fmi3ValueReference[], size_t, const fmi3Int32[], size_t);
    fmi3Status (*GetBoolean)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Boolean[], size_t);
    fmi3Status (*SetBoolean)(fmi3Instance, const fmi3ValueReference[], size_t, const fmi3Boolean[],
                             size_t);
    fmi3Status (*GetOutputDerivatives)(fmi3Instance, const fmi3ValueReference[], size_t,
                                       const fmi3Int32[], fmi3Float64[], size_t);
    fmi3Status (*DoStep)(fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean, fmi3Boolean *,
                         fmi3Boolean *, fmi3Boolean *, fmi3Float64 *);
    fmi3Status (*GetFMUState)(fmi3Instance, fmi3FMUState *);
    fmi3Status (*SetFMUState)(fmi3Instance, fmi3FMUState);
    fmi3Status (*FreeFMUState)(fmi3Instance, fmi3FMUState *);
} Fmi3Functions;

static Fmi3Functions F;
static int loaded = 0;          /* 0 not yet, 1 loaded, -1 failed */
static char load_error[1024];

typedef struct {
    fmi3Instance inner;
    fmi2CallbackFunctions cb;
    char *name;
    fmi3Boolean tolerance_defined, stop_defined;
    fmi3Float64 tolerance, start, stop;
} Adapter;

static void say(const Adapter *a, fmi2Status status, const char *category, const char *fmt, ...) {
    char text[1024];
    va_list args;
    if (a == NULL || a->cb.logger == NULL) return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    a->cb.logger(a->cb.componentEnvironment, a->name, status, category, "%s", text);
}

static void on_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                       fmi3String message) {
    const Adapter *a = (const Adapter *)env;
    say(a, (fmi2Status)status, category ? category : "", "%s", message ? message : "");
}

#define LOAD(sym) \
    if (!(*(void **)&F.sym = dlsym(lib, "fmi3" #sym))) { \
        snprintf(load_error, sizeof load_error, "the FMI 3.0 binary does not export fmi3" #sym); \
        return -1; }

static int load_target(void) {
    Dl_info self;
    char target_file[4096], target[4096];
    FILE *f;
    void *lib;
    size_t n;
    if (loaded) return loaded;
    loaded = -1;
    if (!dladdr((void *)&load_target, &self) || self.dli_fname == NULL) {
        snprintf(load_error, sizeof load_error, "the FMI 3.0 adapter cannot find its own path");
        return -1;
    }
    snprintf(target_file, sizeof target_file, "%s.target", self.dli_fname);
    f = fopen(target_file, "r");
    if (f == NULL) {
        snprintf(load_error, sizeof load_error, "no %s naming the FMI 3.0 binary", target_file);
        return -1;
    }
    n = fread(target, 1, sizeof target - 1, f);
    fclose(f);
    target[n] = '\0';
    while (n > 0 && (target[n - 1] == '\n' || target[n - 1] == '\r')) target[--n] = '\0';
    lib = dlopen(target, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        snprintf(load_error, sizeof load_error, "cannot load the FMI 3.0 binary: %s", dlerror());
        return -1;
    }
    LOAD(InstantiateCoSimulation) LOAD(FreeInstance) LOAD(SetDebugLogging)
    LOAD(EnterInitializationMode) LOAD(ExitInitializationMode) LOAD(Terminate) LOAD(Reset)
    LOAD(GetFloat64) LOAD(SetFloat64) LOAD(GetInt32) LOAD(SetInt32) LOAD(GetBoolean)
    LOAD(SetBoolean) LOAD(DoStep)
    /* optional in the binary; called only where the model description declares them */
    *(void **)&F.GetOutputDerivatives = dlsym(lib, "fmi3GetOutputDerivatives");
    *(void **)&F.GetFMUState = dlsym(lib, "fmi3GetFMUState");
    *(void **)&F.SetFMUState = dlsym(lib, "fmi3SetFMUState");
    *(void **)&F.FreeFMUState = dlsym(lib, "fmi3FreeFMUState");
    loaded = 1;
    return 1;
}

/* "file:///a/b%20c/resources" -> "/a/b c/resources/" (FMI 3.0 takes a path ending in '/') */
static char *resource_path(const char *uri) {
    size_t n = uri ? strlen(uri) : 0;
    char *out = malloc(n + 2), *o = out;
    const char *s = uri ? uri : "";
    if (out == NULL) return NULL;
    if (strncmp(s, "file://", 7) == 0) s += 7;
    for (; *s; ++s) {
        if (s[0] == '%' && s[1] && s[2]) {
            char hex[3] = {s[1], s[2], 0};
            *o++ = (char)strtol(hex, NULL, 16);
            s += 2;
        } else {
            *o++ = *s;
        }
    }
    if (o == out || o[-1] != '/') *o++ = '/';
    *o = '\0';
    return out;
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, int type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                     fmi2Boolean loggingOn) {
    Adapter *a = calloc(1, sizeof *a);
    char *path;
    if (a == NULL) return NULL;
    if (functions) a->cb = *functions;
    a->name = strdup(name ? name : "");
    if (type != 1) {
        say(a, fmi2Error, "error", "FMI 3.0 adapter: only co-simulation is supported");
        goto fail;
    }
    if (load_target() < 0) {
        say(a, fmi2Error, "error", "FMI 3.0 adapter: %s", load_error);
        goto fail;
    }
    path = resource_path(resources);
    a->inner = F.InstantiateCoSimulation(name, guid, path, visible != 0, loggingOn != 0, false,
                                         false, NULL, 0, a, on_message, NULL);
    free(path);
    if (a->inner == NULL) goto fail;
    return a;
fail:
    free(a->name);
    free(a);
    return NULL;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Adapter *a = c;
    if (a == NULL) return;
    F.FreeInstance(a->inner);
    free(a->name);
    free(a);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    return (fmi2Status)F.SetDebugLogging(((Adapter *)c)->inner, on != 0, n, cats);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    Adapter *a = c;
    a->tolerance_defined = tolDefined != 0;
    a->tolerance = tol;
    a->start = start;
    a->stop_defined = stopDefined != 0;
    a->stop = stop;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Adapter *a = c;
    return (fmi2Status)F.EnterInitializationMode(a->inner, a->tolerance_defined, a->tolerance,
                                                 a->start, a->stop_defined, a->stop);
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return (fmi2Status)F.ExitInitializationMode(((Adapter *)c)->inner);
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) { return (fmi2Status)F.Terminate(((Adapter *)c)->inner); }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { return (fmi2Status)F.Reset(((Adapter *)c)->inner); }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    return (fmi2Status)F.GetFloat64(((Adapter *)c)->inner, vr, n, v, n);
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    return (fmi2Status)F.SetFloat64(((Adapter *)c)->inner, vr, n, v, n);
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    return (fmi2Status)F.GetInt32(((Adapter *)c)->inner, vr, n, (fmi3Int32 *)v, n);
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer v[]) {
    return (fmi2Status)F.SetInt32(((Adapter *)c)->inner, vr, n, (const fmi3Int32 *)v, n);
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    fmi3Boolean *b = calloc(n ? n : 1, sizeof *b);
    fmi2Status status;
    size_t i;
    if (b == NULL) return fmi2Error;
    status = (fmi2Status)F.GetBoolean(((Adapter *)c)->inner, vr, n, b, n);
    for (i = 0; i < n; ++i) v[i] = b[i] ? 1 : 0;
    free(b);
    return status;
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean v[]) {
    fmi3Boolean *b = calloc(n ? n : 1, sizeof *b);
    fmi2Status status;
    size_t i;
    if (b == NULL) return fmi2Error;
    for (i = 0; i < n; ++i) b[i] = v[i] != 0;
    status = (fmi2Status)F.SetBoolean(((Adapter *)c)->inner, vr, n, b, n);
    free(b);
    return status;
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    say(c, fmi2Error, "error", "FMI 3.0 adapter: String variables are not supported");
    return fmi2Error;
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                const fmi2String v[]) {
    say(c, fmi2Error, "error", "FMI 3.0 adapter: String variables are not supported");
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real v[]) {
    if (F.GetOutputDerivatives == NULL) {
        say(c, fmi2Error, "error", "FMI 3.0 adapter: the binary has no fmi3GetOutputDerivatives");
        return fmi2Error;
    }
    return (fmi2Status)F.GetOutputDerivatives(((Adapter *)c)->inner, vr, n, (const fmi3Int32 *)order, v, n);
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real v[]) {
    say(c, fmi2Error, "error", "FMI 3.0 adapter: FMI 3.0 co-simulation has no input derivatives");
    return fmi2Error;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Adapter *a = c;
    fmi3Boolean event = false, terminate = false, early = false;
    fmi3Float64 last = t;
    fmi3Status status = F.DoStep(a->inner, t, h, noSetPrior != 0, &event, &terminate, &early, &last);
    if (status > fmi3Warning) return (fmi2Status)status;
    if (terminate) {
        say(a, fmi2Error, "error", "the FMU asked to terminate the simulation at t = %.9g s", last);
        return fmi2Error;
    }
    if (early) {
        say(a, fmi2Error, "error", "the FMU returned early at t = %.9g s (not requested)", last);
        return fmi2Error;
    }
    if (event) {
        say(a, fmi2Error, "error", "the FMU needs event handling at t = %.9g s; GridSync runs "
             "FMI 3.0 co-simulation without event mode", last);
        return fmi2Error;
    }
    return (fmi2Status)status;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    if (F.GetFMUState == NULL) return fmi2Error;
    return (fmi2Status)F.GetFMUState(((Adapter *)c)->inner, s);
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    if (F.SetFMUState == NULL) return fmi2Error;
    return (fmi2Status)F.SetFMUState(((Adapter *)c)->inner, s);
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    if (F.FreeFMUState == NULL) return fmi2Error;
    return (fmi2Status)F.FreeFMUState(((Adapter *)c)->inner, s);
}
