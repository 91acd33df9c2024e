/* servoctc FMU: the state of one instance of a controller or plant FMU and what the FMI
 * API (servoctc_fmi2.c) calls to run it (servoctc_fmu.c). Fixed text, the same for every
 * FMU; the scenario's numbers are in servoctc_fmu_data.h / servoctc_fmu_data.c, generated
 * by servoctc (SV_FMU_PLANT defined there: the plant FMU, else the controller FMU).
 *
 * Variables: every Real variable is r[vr] of the state, every Integer variable i[vr]
 * (value references count from 0 in each type); their kinds and start values are the
 * tables sv_fmu_real_kind, sv_fmu_real_start and sv_fmu_int_start. SI units. */
#ifndef SERVOCTC_FMU_H
#define SERVOCTC_FMU_H

#include <stddef.h>

#include "servoctc_rt.h"
#include "servoctc_fmu_data.h"

/* kinds of Real variables (sv_fmu_real_kind) */
#define SV_FMU_INPUT 0     /* settable until the instance terminates */
#define SV_FMU_OUTPUT 1    /* not settable */
#define SV_FMU_PARAMETER 2 /* fixed: settable until fmi2ExitInitializationMode */
#define SV_FMU_COMPILED 3  /* fixed and compiled in (the controller's h): no other value */

/* what a call returns (mapped to the API's OK, Discard, Error) */
#define SV_FMU_OK 0
#define SV_FMU_DISCARD 1
#define SV_FMU_ERROR 2

/* modes of an instance */
#define SV_FMU_INSTANTIATED 0
#define SV_FMU_INITIALIZATION 1
#define SV_FMU_STEPPING 2
#define SV_FMU_TERMINATED 3
#define SV_FMU_FAILED 4

/* a requested time or step size within this fraction of the step is taken as equal */
#define SV_FMU_TIME_TOL 1e-6

/* the part of an instance fmi2GetFMUstate saves */
typedef struct {
  double r[SV_FMU_NREAL];
  int i[SV_FMU_NINT + 1];
  double z[SV_NZ];     /* the controller's desired state z_k = [q^d, y^d, u, lambda^d] */
  long k;              /* communication steps taken */
  double t;            /* the instance's time, s */
  int mode;
} sv_fmu_state;

/* the parameters of an instance, set from its state by sv_fmu_setup */
typedef struct {
#ifdef SV_FMU_PLANT
  sv_plant_params P;
#else
  sv_ctrl_params P;
  double KP[SV_N * SV_N], KD[SV_N * SV_N]; /* column-major, N/m and N s/m */
#endif
} sv_fmu_params;

/* start values: r, i, z and the time (fmi2Instantiate, fmi2Reset) */
void sv_fmu_start(sv_fmu_state *s);
/* the parameters from the state's parameter variables (fmi2ExitInitializationMode) */
void sv_fmu_setup(sv_fmu_params *m, const sv_fmu_state *s);
/* set Real variable vr to v; SV_FMU_ERROR with the reason in msg */
int sv_fmu_set_real(sv_fmu_state *s, unsigned vr, double v, char *msg, size_t len);
/* the communication step [t, t + H]; SV_FMU_DISCARD (the state unchanged) or
 * SV_FMU_ERROR with the one-line reason in msg */
int sv_fmu_step(const sv_fmu_params *m, sv_fmu_state *s, double t, double H, char *msg,
                size_t len);

#endif
