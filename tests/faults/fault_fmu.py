"""A real FMI 2.0 co-simulation FMU that fails on purpose, compiled from C with gcc by the tests.

``fault_plant.fmu`` has the variables of ``arm2_vertical`` that ``rig_config/s001_pid.toml``
uses (inputs ``tau1``, ``tau2``; outputs ``theta1``, ``theta2``, ``omega1``, ``omega2``: two
damped joints), so that config runs it with ``plant.fmu`` pointed at it. Two fixed Integer
parameters choose the failure: ``fault`` (0 none, 1 segfault, 2 abort, 3 hang, 4 hang in
fmi2GetReal, 5 one stall of 30 ms) happens in ``fmi2DoStep`` (or ``fmi2GetReal``) after
``fault_step`` completed steps. A hang blocks in ``sleep`` (it never spins); a stall sleeps once
and the plant goes on. Before failing it says so on stderr.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

C_SOURCE = r"""
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;  /* fmi2OK = 0, fmi2Error = 3 */
#define EXPORT __attribute__((visibility("default")))
#define OK 0
#define ERROR 3

typedef struct {
    double tau[2], theta[2], omega[2];
    int fault, fault_step, steps;
} Plant;

static void fail(Plant *p, const char *where) {
    fprintf(stderr, "fault_plant: fault %d in %s after %d steps\n", p->fault, where, p->steps);
    fflush(stderr);
    if (p->fault == 1) { volatile int *null = NULL; *null = 1; }
    if (p->fault == 2) abort();
    for (;;) sleep(1000);  /* 3, 4: hang, blocked (never spinning) */
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, int on, size_t n, const char *const cat[]) { return OK; }
EXPORT fmi2Component fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
                                     const void *callbacks, int visible, int logging) {
    return calloc(1, sizeof(Plant));
}
EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, int tol_def, double tol, double t0, int stop_def,
                                      double stop) { return OK; }
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { return OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Plant *p = c; int f = p->fault, s = p->fault_step;
    memset(p, 0, sizeof *p); p->fault = f; p->fault_step = s; return OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, double v[]) {
    Plant *p = c;
    if (p->fault == 4 && p->steps == p->fault_step && p->steps > 0) fail(p, "fmi2GetReal");
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: case 1: v[i] = p->tau[vr[i]]; break;
        case 2: case 3: v[i] = p->theta[vr[i] - 2]; break;
        case 4: case 5: v[i] = p->omega[vr[i] - 4]; break;
        default: return ERROR;
        }
    }
    return OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const double v[]) {
    Plant *p = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 1) return ERROR;
        p->tau[vr[i]] = v[i];
    }
    return OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, int v[]) {
    Plant *p = c;
    for (size_t i = 0; i < n; i++) v[i] = vr[i] == 100 ? p->fault : p->fault_step;
    return OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const int v[]) {
    Plant *p = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 100) p->fault = v[i];
        else if (vr[i] == 101) p->fault_step = v[i];
        else return ERROR;
    }
    return OK;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, double t, double h, int no_set_prior) {
    Plant *p = c;
    if (p->fault >= 1 && p->fault <= 3 && p->steps == p->fault_step) fail(p, "fmi2DoStep");
    if (p->fault == 5 && p->steps == p->fault_step) usleep(30000);  /* the host stalls the rig once */
    for (int j = 0; j < 2; j++) {  /* J = 0.05 kg m2, viscous 0.5 N m s, semi-implicit Euler */
        p->omega[j] += h * (p->tau[j] - 0.5 * p->omega[j]) / 0.05;
        p->theta[j] += h * p->omega[j];
    }
    p->steps++;
    return OK;
}

/* the rest of the FMI 2.0 co-simulation API, refused */
#define REFUSE(name, ...) EXPORT fmi2Status name(__VA_ARGS__) { return ERROR; }
REFUSE(fmi2GetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, int v[])
REFUSE(fmi2SetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, const int v[])
REFUSE(fmi2GetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, const char *v[])
REFUSE(fmi2SetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, const char *const v[])
REFUSE(fmi2GetFMUstate, fmi2Component c, void **s)
REFUSE(fmi2SetFMUstate, fmi2Component c, void *s)
REFUSE(fmi2FreeFMUstate, fmi2Component c, void **s)
REFUSE(fmi2SerializedFMUstateSize, fmi2Component c, void *s, size_t *size)
REFUSE(fmi2SerializeFMUstate, fmi2Component c, void *s, char *b, size_t size)
REFUSE(fmi2DeSerializeFMUstate, fmi2Component c, const char *b, size_t size, void **s)
REFUSE(fmi2GetDirectionalDerivative, fmi2Component c, const fmi2ValueReference u[], size_t nu,
       const fmi2ValueReference z[], size_t nz, const double dv[], double dz[])
REFUSE(fmi2SetRealInputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
       const int order[], const double v[])
REFUSE(fmi2GetRealOutputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
       const int order[], double v[])
REFUSE(fmi2CancelStep, fmi2Component c)
REFUSE(fmi2GetStatus, fmi2Component c, int kind, int *v)
REFUSE(fmi2GetRealStatus, fmi2Component c, int kind, double *v)
REFUSE(fmi2GetIntegerStatus, fmi2Component c, int kind, int *v)
REFUSE(fmi2GetBooleanStatus, fmi2Component c, int kind, int *v)
REFUSE(fmi2GetStringStatus, fmi2Component c, int kind, const char **v)
"""

MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="fault_plant" guid="{6c1c0a52-7d0e-4c55-9d37-0f4a1b2c3d4e}"
    generationTool="hil tests (gcc)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="fault_plant" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="N.m"/><Unit name="rad"/><Unit name="rad/s"/>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="5" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="tau1" valueReference="0" causality="input" variability="continuous"><Real start="0" unit="N.m"/></ScalarVariable>
    <ScalarVariable name="tau2" valueReference="1" causality="input" variability="continuous"><Real start="0" unit="N.m"/></ScalarVariable>
    <ScalarVariable name="theta1" valueReference="2" causality="output" variability="continuous"><Real unit="rad"/></ScalarVariable>
    <ScalarVariable name="theta2" valueReference="3" causality="output" variability="continuous"><Real unit="rad"/></ScalarVariable>
    <ScalarVariable name="omega1" valueReference="4" causality="output" variability="continuous"><Real unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="omega2" valueReference="5" causality="output" variability="continuous"><Real unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="fault" valueReference="100" causality="parameter" variability="fixed" description="0 none, 1 segfault, 2 abort, 3 hang in fmi2DoStep, 4 hang in fmi2GetReal"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="fault_step" valueReference="101" causality="parameter" variability="fixed" description="completed steps before the fault"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3"/><Unknown index="4"/><Unknown index="5"/><Unknown index="6"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3"/><Unknown index="4"/><Unknown index="5"/><Unknown index="6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""  # noqa: E501 - one variable a line reads best

FAULTS = {"none": 0, "segfault": 1, "abort": 2, "hang": 3, "hang_get_real": 4, "stall": 5}


def build_fault_fmu(out_dir: Path) -> Path:
    """Compile ``fault_plant.fmu`` into ``out_dir`` with gcc; returns its path."""
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise RuntimeError("no C compiler (gcc) on PATH")
    src = out_dir / "fault_plant_src"
    (src / "binaries" / "linux64").mkdir(parents=True, exist_ok=True)
    (src / "sources").mkdir(exist_ok=True)
    (src / "sources" / "fault_plant.c").write_text(C_SOURCE)
    (src / "modelDescription.xml").write_text(MODEL_DESCRIPTION)
    subprocess.run([gcc, "-shared", "-fPIC", "-O2", "-Wall", "-fvisibility=hidden", "-o",
                    str(src / "binaries" / "linux64" / "fault_plant.so"), str(src / "sources" / "fault_plant.c")],
                   check=True, capture_output=True, text=True)
    fmu = out_dir / "fault_plant.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        for path in sorted(src.rglob("*")):
            if path.is_file():
                z.write(path, path.relative_to(src).as_posix())
    return fmu


def fault_overrides(fmu: Path, fault: str, after_steps: int) -> list[str]:
    """``--set`` overrides that run ``rig_config/s001_pid.toml`` on the fault FMU."""
    return [f'plant.fmu="{fmu}"', f"plant.parameters.fault={FAULTS[fault]}",
            f"plant.parameters.fault_step={after_steps}"]
