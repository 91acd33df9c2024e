/* servoctc runtime, the closed loop with MuJoCo as the plant (servoctc.plants.MujocoPlant):
 * the loop of the paper's Fig. 2 with, per row, the compiled controller step, the
 * generated map from natural coordinates to MuJoCo's qpos/qvel, mj_step and the map back.
 *
 * A library of its own per MuJoCo plant (servoctc.backends.compiled._mujoco): its
 * generated part, servoctc_mj_model.h and servoctc_gen_mjmap.c, holds the sizes and the
 * two maps (CasADi code generation of the plant's CasADi functions):
 *   sv_map_mj  (q, qdot, near) -> (qpos, qvel, ok)   ok = 0: map this state in Python
 *   sv_map_nat (qpos, qvel)    -> (q, qdot)
 * The controller step and mj_step are called through the addresses in sv_mj_params (the
 * controller's own compiled library, and the libmujoco the mujoco package loaded), so
 * that this file needs neither MuJoCo's headers nor the controller's code. Each row does
 * what MujocoPlant.step does from Python, in the same order on the same memory (MjData's
 * qpos, qvel, ctrl): the same numbers. No allocation; stack memory of fixed size. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include <math.h>
#include <string.h>
#include <time.h>

#include "servoctc_status.h"
#include "servoctc_params_types.h"
#include "servoctc_mj_types.h"
#include "servoctc_mj_model.h"

/* sv_ctrl_step of servoctc_rt.h, its parameters opaque here */
typedef int (*sv_ctrl_step_fn)(const void *P, const double *qd_i, const double *yd_i,
                               const double *q, const double *qdot, const double *p,
                               double *z, sv_step_info *info);
/* mujoco.h: void mj_step(const mjModel *m, mjData *d); */
typedef void (*sv_mj_step_fn)(const void *m, void *d);

static double sv_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One plant step from (q, qdot) with u held: the map into MjData's qpos and qvel, ctrl = u,
 * M->substeps mj_step, a finite state, near = qpos, the map back into (q1, qdot1).
 * times (or NULL) += the seconds of mj_step and of the two maps. */
static int sv_mj_plant(const sv_mj_params *M, const double *q, const double *qdot,
                       const double *u, double *q1, double *qdot1, double *times) {
  const double *arg[SV_MAP_SZ_ARG + 3];
  double *res[SV_MAP_SZ_RES + 3];
  sv_casadi_int iw[SV_MAP_SZ_IW + 1];
  double w[SV_MAP_SZ_W + 1];
  double ok = 1.0, t0 = 0.0, t1 = 0.0, t2 = 0.0;
  double *qpos = M->qpos, *qvel = M->qvel;
  sv_mj_step_fn step = (sv_mj_step_fn)M->mj_step;
  if (times) t0 = sv_now();
  arg[0] = q; arg[1] = qdot; arg[2] = M->near;
  res[0] = qpos; res[1] = qvel; res[2] = &ok;
  if (sv_map_mj(arg, res, iw, w, 0)) return SV_MJ_MAP_ERROR;
  if (ok == 0.0) return SV_MJ_MAP;
  memcpy(M->ctrl_in, u, sizeof(double) * SV_NU);
  if (times) t1 = sv_now();
  for (int s = 0; s < M->substeps; ++s) step(M->mj_model, M->mj_data);
  if (times) t2 = sv_now();
  for (int k = 0; k < SV_NQ; ++k)
    if (!isfinite(qpos[k])) return SV_PLANT_NONFINITE;
  for (int k = 0; k < SV_NV; ++k)
    if (!isfinite(qvel[k])) return SV_PLANT_NONFINITE;
  memcpy(M->near, qpos, sizeof(double) * SV_NQ);
  arg[0] = qpos; arg[1] = qvel;
  res[0] = q1; res[1] = qdot1;
  if (sv_map_nat(arg, res, iw, w, 0)) return SV_MJ_MAP_ERROR;
  if (times) {
    times[0] += t2 - t1;
    times[1] += (t1 - t0) + (sv_now() - t2);
  }
  return SV_OK;
}

/* Rows i0 <= i < i1 of a run of N steps, as sv_simulate (servoctc_rt.h) with the MuJoCo
 * plant; times ((N+1) x 3, or NULL) receives per row the seconds of mj_step, of the maps
 * and of the whole row (the controller step and the plant step). Returns the rows completed; a failed controller step returns its row, a failed
 * plant step the next one, with fail->status its code: SV_PLANT_NONFINITE, SV_MJ_MAP_ERROR
 * (a map reported an error), or SV_MJ_MAP (row returned - 1 needs its plant step mapped in Python; its
 * controller step is done). */
long sv_simulate_mujoco(const sv_mj_params *M, long i0, long i1, long N, const double *p_all,
                        double *Q, double *Qdot, double *Z, int *iters, double *resid,
                        double *tstep, double *times, sv_step_info *fail) {
  sv_step_info info;
  int changes = 0;
  sv_ctrl_step_fn ctrl_step = (sv_ctrl_step_fn)M->ctrl_step;
  for (long i = i0; i < i1; ++i) {
    const double *zi = Z + i * SV_NZ;
    double *z1 = Z + (i + 1) * SV_NZ;
    double *q = Q + i * SV_N, *qdot = Qdot + i * SV_N;
    memcpy(z1, zi, sizeof(double) * SV_NZ);
    double t0 = sv_now();
    int st = ctrl_step(M->ctrl, zi, zi + SV_N, q, qdot, p_all + (i + 1) * SV_LG, z1, &info);
    tstep[i] = sv_now() - t0;
    iters[i] = info.iterations;
    resid[i] = info.residual;
    changes += info.active_changes;
    if (st) { *fail = info; fail->active_changes = changes; return i; }
    if (i < N) {
      if (times) times[3 * i] = times[3 * i + 1] = 0.0;
      st = sv_mj_plant(M, q, qdot, z1 + 2 * SV_N, q + SV_N, qdot + SV_N,
                       times ? times + 3 * i : 0);
      if (st) {
        fail->status = st; fail->iterations = 0;
        fail->residual = NAN; fail->residual0 = NAN;
        fail->active_changes = changes;
        return i + 1;
      }
      if (times) times[3 * i + 2] = sv_now() - t0;
    }
  }
  fail->status = SV_OK;
  fail->active_changes = changes;
  return i1;
}
