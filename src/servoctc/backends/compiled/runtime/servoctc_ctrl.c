/* servoctc runtime, controller part: dense LU and the Newton iteration of eq. (8).
 * See servoctc_rt.h for the conventions. */
#include <math.h>
#include <string.h>

#include "servoctc_rt.h"

int sv_lu_solve(int n, double *restrict A, double *restrict b) {
  for (int k = 0; k < n; ++k) {
    double *restrict ck = A + (long)k * n;
    int p = k;
    double amax = fabs(ck[k]);
    for (int i = k + 1; i < n; ++i) {
      double v = fabs(ck[i]);
      if (!(v <= amax)) { amax = v; p = i; } /* a NaN wins and propagates, as in LAPACK */
    }
    if (amax == 0.0) return 1;
    if (p != k) {
      for (int j = k; j < n; ++j) {
        double *cj = A + (long)j * n, t = cj[k];
        cj[k] = cj[p]; cj[p] = t;
      }
      double t = b[k]; b[k] = b[p]; b[p] = t;
    }
    double inv = 1.0 / ck[k];
    for (int i = k + 1; i < n; ++i) ck[i] *= inv; /* multipliers l_ik */
    for (int j = k + 1; j < n; ++j) {
      double *restrict cj = A + (long)j * n;
      double akj = cj[k];
      if (akj != 0.0)
        for (int i = k + 1; i < n; ++i) cj[i] -= ck[i] * akj;
    }
    double bk = b[k];
    if (bk != 0.0)
      for (int i = k + 1; i < n; ++i) b[i] -= ck[i] * bk;
  }
  for (int k = n - 1; k >= 0; --k) {
    double *ck = A + (long)k * n;
    b[k] /= ck[k];
    double bk = b[k];
    for (int i = 0; i < k; ++i) b[i] -= ck[i] * bk;
  }
  return 0;
}

#ifndef SV_PLANT_ONLY
static double sv_norm_inf(int n, const double *x) {
  double r = 0.0;
  for (int i = 0; i < n; ++i) {
    double a = fabs(x[i]);
    if (!(a <= r)) r = a; /* propagates NaN */
  }
  return r;
}

/* The Newton direction: solve J x = F in place (x in F). The first SV_N rows of eq. (8),
 * q^d_{i+1} - q^d_i - h y^d_{i+1} = 0, give J = [[I, C], [D, E]] with the identity on the
 * q^d columns; then x2 = (E - D C)^-1 (F2 - D F1) and x1 = F1 - C x2, an LU of order
 * SV_NZ - SV_N instead of SV_NZ (the same step, fewer flops). If the block is not exactly
 * the identity (a residual of another form), the dense LU of J is used. */
static int sv_newton_direction(double *J, double *F) {
  enum { n = SV_N, r = SV_NZ - SV_N };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      if (J[i + j * SV_NZ] != (i == j ? 1.0 : 0.0)) return sv_lu_solve(SV_NZ, J, F);
  double R[r * r + 1], b[r + 1];
  for (int j = 0; j < r; ++j) {
    const double *Cj = J + (long)(n + j) * SV_NZ;    /* column n + j, rows 0..n-1 */
    const double *Ej = Cj + n;                        /* column n + j, rows n.. */
    double *Rj = R + (long)j * r;
    for (int i = 0; i < r; ++i) Rj[i] = Ej[i];
    for (int k = 0; k < n; ++k) {
      double c = Cj[k];
      if (c != 0.0) {
        const double *Dk = J + (long)k * SV_NZ + n;   /* column k, rows n.. */
        for (int i = 0; i < r; ++i) Rj[i] -= Dk[i] * c;
      }
    }
  }
  for (int i = 0; i < r; ++i) b[i] = F[n + i];
  for (int k = 0; k < n; ++k) {
    double f = F[k];
    if (f != 0.0) {
      const double *Dk = J + (long)k * SV_NZ + n;
      for (int i = 0; i < r; ++i) b[i] -= Dk[i] * f;
    }
  }
  if (sv_lu_solve(r, R, b)) return 1;
  for (int k = 0; k < n; ++k) {
    double x = F[k];
    for (int j = 0; j < r; ++j) x -= J[k + (long)(n + j) * SV_NZ] * b[j];
    F[k] = x;
  }
  for (int i = 0; i < r; ++i) F[n + i] = b[i];
  return 0;
}

int sv_ctrl_step(const sv_ctrl_params *P, const double *qd_i, const double *yd_i,
                 const double *q, const double *qdot, const double *p, double *z,
                 sv_step_info *info) {
  double F[SV_NZ + 1], Fp[SV_NZ + 1], J[SV_NZ * SV_NZ + 1];
  const double *arg[SV_SZ_ARG];
  double *res[SV_SZ_RES];
  sv_casadi_int iw[SV_SZ_IW + 1];
  double w[SV_SZ_W + 1];
  const double h = P->h;
  for (int i = 0; i < SV_N; ++i)
    if (!isfinite(q[i]) || !isfinite(qdot[i])) goto bad_input;
  for (int i = 0; i < SV_L; ++i)
    if (!isfinite(p[i])) goto bad_input;
  arg[0] = z; arg[1] = qd_i; arg[2] = yd_i; arg[3] = q; arg[4] = qdot; arg[5] = p;
  arg[6] = P->KP; arg[7] = P->KD; arg[8] = &h; arg[9] = P->Minv; arg[10] = P->Qg;
  double r = NAN, r0 = NAN;
  int it = 0, status = SV_MAX_ITER;
  for (it = 0;; ++it) {
    res[0] = F; res[1] = J;
    if (P->exact ? sv_ctrl_FJ(arg, res, iw, w, 0) : sv_ctrl_F(arg, res, iw, w, 0)) {
      status = SV_EVAL_ERROR; break;
    }
    r = sv_norm_inf(SV_NZ, F);
    if (it == 0) r0 = r;
    if (!isfinite(r)) { status = SV_NONFINITE; break; }
    if (r <= P->tol) { status = SV_OK; break; }
    if (it == P->max_iter) { status = SV_MAX_ITER; break; }
    if (!P->exact) { /* forward differences, as the VM backend */
      for (int j = 0; j < SV_NZ; ++j) {
        double zj = z[j], dz = P->fd_step * fmax(1.0, fabs(zj));
        z[j] = zj + dz;
        res[0] = Fp;
        if (sv_ctrl_F(arg, res, iw, w, 0)) { z[j] = zj; status = SV_EVAL_ERROR; goto done; }
        z[j] = zj;
        for (int i = 0; i < SV_NZ; ++i) J[i + j * SV_NZ] = (Fp[i] - F[i]) / dz;
      }
    }
    if (sv_newton_direction(J, F)) { status = SV_SINGULAR; break; }
    for (int i = 0; i < SV_NZ; ++i) z[i] -= F[i];
  }
  goto done;
bad_input:
  info->iterations = 0;
  info->status = SV_BAD_INPUT;
  info->residual = NAN;
  info->residual0 = NAN;
  return SV_BAD_INPUT;
done:
  info->iterations = it;
  info->status = status;
  info->residual = r;
  info->residual0 = r0;
  return status;
}
#endif /* SV_PLANT_ONLY */
