/* servoctc runtime, plant and closed loop: RK4 on the Baumgarte-stabilised eq. (15) and
 * the loop of the paper's Fig. 2. See servoctc_rt.h for the conventions. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include <math.h>
#include <string.h>
#include <time.h>

#include "servoctc_rt.h"

#define SV_NK (SV_N + SV_M)

int sv_plant_acc(const sv_plant_params *P, const double *q, const double *qdot,
                 const double *u, double *qdd, double *lam) {
  /* eq. (15) by its Schur complement on the constant M (natural coordinates):
   *   x = M^-1 Q,  Y = M^-1 Phi_q^T,  (Phi_q Y) lambda = Phi_q x - c,  qdd = x - Y lambda,
   * with Q = Q_g + H u and c the constraint right-hand side; sv_kkt gives Phi_q (rows
   * SV_N.. of A's first SV_N columns) and [Q; c]. */
  double A[SV_NK * SV_NK + 1], b[SV_NK + 1];
  const double *arg[SV_SZ_ARG];
  double *res[SV_SZ_RES];
  sv_casadi_int iw[SV_SZ_IW + 1];
  double w[SV_SZ_W + 1];
  arg[0] = q; arg[1] = qdot; arg[2] = u; arg[3] = P->M; arg[4] = P->Qg;
  arg[5] = &P->alpha; arg[6] = &P->beta;
  res[0] = A; res[1] = b;
  if (sv_kkt(arg, res, iw, w, 0)) return SV_EVAL_ERROR;
  const double *Mi = P->Minv;
  double x[SV_N];
  for (int i = 0; i < SV_N; ++i) x[i] = 0.0;
  for (int k = 0; k < SV_N; ++k) {
    double bk = b[k];
    for (int i = 0; i < SV_N; ++i) x[i] += Mi[i + k * SV_N] * bk;
  }
#if SV_M > 0
  double Y[SV_N * SV_M], S[SV_M * SV_M], l[SV_M];
  /* Phi_q[j][k] = A[SV_N + j + k * SV_NK] */
  for (int j = 0; j < SV_M; ++j) {
    double *Yj = Y + j * SV_N;
    for (int i = 0; i < SV_N; ++i) Yj[i] = 0.0;
    for (int k = 0; k < SV_N; ++k) {
      double pjk = A[SV_N + j + k * SV_NK];
      if (pjk != 0.0)
        for (int i = 0; i < SV_N; ++i) Yj[i] += Mi[i + k * SV_N] * pjk;
    }
  }
  for (int j = 0; j < SV_M; ++j) {
    double s = 0.0;
    for (int k = 0; k < SV_N; ++k) s += A[SV_N + j + k * SV_NK] * x[k];
    l[j] = s - b[SV_N + j];
    for (int c = 0; c < SV_M; ++c) {
      double t = 0.0;
      for (int k = 0; k < SV_N; ++k) t += A[SV_N + j + k * SV_NK] * Y[k + c * SV_N];
      S[j + c * SV_M] = t;
    }
  }
  if (sv_lu_solve(SV_M, S, l)) return SV_PLANT_SINGULAR;
  for (int i = 0; i < SV_N; ++i) {
    double v = x[i];
    for (int j = 0; j < SV_M; ++j) v -= Y[i + j * SV_N] * l[j];
    qdd[i] = v;
  }
  if (lam) memcpy(lam, l, sizeof(double) * SV_M);
#else
  memcpy(qdd, x, sizeof(double) * SV_N);
  (void)lam;
#endif
  return SV_OK;
}

int sv_plant_step(const sv_plant_params *P, const double *q, const double *qdot,
                  const double *u, double h, double *q_next, double *qdot_next) {
  double qq[SV_N], vv[SV_N], qt[SV_N], vt[SV_N];
  double k1v[SV_N], k2q[SV_N], k2v[SV_N], k3q[SV_N], k3v[SV_N], k4q[SV_N], k4v[SV_N];
  int st;
  const double hs = h / P->substeps, h2 = hs / 2, h6 = hs / 6;
  memcpy(qq, q, sizeof qq);
  memcpy(vv, qdot, sizeof vv);
  for (int s = 0; s < P->substeps; ++s) {
    /* k1q = vv */
    if ((st = sv_plant_acc(P, qq, vv, u, k1v, 0))) return st;
    for (int i = 0; i < SV_N; ++i) { qt[i] = qq[i] + h2 * vv[i]; vt[i] = vv[i] + h2 * k1v[i]; }
    memcpy(k2q, vt, sizeof k2q);
    if ((st = sv_plant_acc(P, qt, vt, u, k2v, 0))) return st;
    for (int i = 0; i < SV_N; ++i) { qt[i] = qq[i] + h2 * k2q[i]; vt[i] = vv[i] + h2 * k2v[i]; }
    memcpy(k3q, vt, sizeof k3q);
    if ((st = sv_plant_acc(P, qt, vt, u, k3v, 0))) return st;
    for (int i = 0; i < SV_N; ++i) { qt[i] = qq[i] + hs * k3q[i]; vt[i] = vv[i] + hs * k3v[i]; }
    memcpy(k4q, vt, sizeof k4q);
    if ((st = sv_plant_acc(P, qt, vt, u, k4v, 0))) return st;
    for (int i = 0; i < SV_N; ++i) {
      qq[i] = qq[i] + h6 * (vv[i] + 2 * k2q[i] + 2 * k3q[i] + k4q[i]);
      vv[i] = vv[i] + h6 * (k1v[i] + 2 * k2v[i] + 2 * k3v[i] + k4v[i]);
    }
  }
  for (int i = 0; i < SV_N; ++i)
    if (!isfinite(qq[i]) || !isfinite(vv[i])) return SV_PLANT_NONFINITE;
  memcpy(q_next, qq, sizeof qq);
  memcpy(qdot_next, vv, sizeof vv);
  return SV_OK;
}

#ifndef SV_PLANT_ONLY
double sv_monotonic_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* the closed loop is the real loop's (servoctc_real.c) without sensor, actuators and
 * disturbances: one loop, one case loop */
long sv_simulate(const sv_ctrl_params *C, const sv_plant_params *P, long i0, long i1, long N,
                 const double *p_all, double *Q, double *Qdot, double *Z, int *iters,
                 double *resid, double *tstep, sv_step_info *fail) {
  return sv_simulate_real(C, P, NULL, i0, i1, N, p_all, Q, Qdot, Z, iters, resid, tstep, NULL,
                          NULL, NULL, fail);
}

void sv_simulate_batch(long ncases, const sv_ctrl_params *C, const sv_plant_params *P, long N,
                       const double *p_all, double *Q, double *Qdot, double *Z, int *iters,
                       double *resid, double *tstep, long *rows, sv_step_info *fail) {
  sv_simulate_real_batch(ncases, C, P, NULL, N, p_all, Q, Qdot, Z, iters, resid, tstep, NULL,
                         NULL, NULL, rows, fail);
}

long sv_track(const sv_plant_params *P, long i0, long i1, long N, double h, const double *Xd,
              const double *Uff, const double *K, double *Q, double *Qdot, double *U,
              double *tstep, int *status) {
  double dx[2 * SV_N + 1];
  for (long i = i0; i < i1; ++i) {
    double *q = Q + i * SV_N, *qdot = Qdot + i * SV_N, *u = U + i * SV_L;
    const double *xd = Xd + i * 2 * SV_N;
    const long j = i < N ? i + 1 : N;          /* u_ff[i+1], held on [t_i, t_{i+1}] */
    const double *Ki = K + (i < N ? i : N - 1) * SV_L * 2 * SV_N;
    double t0 = sv_monotonic_s();
    for (int c = 0; c < SV_N; ++c) {
      dx[c] = q[c] - xd[c];
      dx[SV_N + c] = qdot[c] - xd[SV_N + c];
    }
    for (int r = 0; r < SV_L; ++r) {
      double s = 0.0;
      for (int c = 0; c < 2 * SV_N; ++c) s += Ki[r * 2 * SV_N + c] * dx[c];
      u[r] = Uff[j * SV_L + r] - s;
    }
    tstep[i] = sv_monotonic_s() - t0;
    if (i < N) {
      int st = sv_plant_step(P, q, qdot, u, h, q + SV_N, qdot + SV_N);
      if (st) { *status = st; return i + 1; }
    }
  }
  *status = SV_OK;
  return i1;
}
#endif /* SV_PLANT_ONLY */
