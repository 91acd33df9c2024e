/* servoctc runtime, controller part: dense LU and the Newton iteration of eq. (8).
 * See servoctc_rt.h for the conventions. */
#include <math.h>
#include <string.h>

#include "servoctc_rt.h"

/* LU with partial pivoting of A (n x n, column-major, overwritten) applied to the nrhs
 * columns of B (n x nrhs, overwritten by the solutions). Returns 1 on a zero pivot. */
static int sv_lu_solve_many(int n, double *restrict A, double *restrict B, int nrhs) {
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
      for (int r = 0; r < nrhs; ++r) {
        double *br = B + (long)r * n, t = br[k];
        br[k] = br[p]; br[p] = t;
      }
    }
    double inv = 1.0 / ck[k];
    for (int i = k + 1; i < n; ++i) ck[i] *= inv;
    for (int j = k + 1; j < n; ++j) {
      double *restrict cj = A + (long)j * n;
      double akj = cj[k];
      if (akj != 0.0)
        for (int i = k + 1; i < n; ++i) cj[i] -= ck[i] * akj;
    }
    for (int r = 0; r < nrhs; ++r) {
      double *restrict br = B + (long)r * n;
      double bk = br[k];
      if (bk != 0.0)
        for (int i = k + 1; i < n; ++i) br[i] -= ck[i] * bk;
    }
  }
  for (int r = 0; r < nrhs; ++r) {
    double *br = B + (long)r * n;
    for (int k = n - 1; k >= 0; --k) {
      double *ck = A + (long)k * n;
      br[k] /= ck[k];
      double bk = br[k];
      for (int i = 0; i < k; ++i) br[i] -= ck[i] * bk;
    }
  }
  return 0;
}

/* the one right-hand side b (overwritten by the solution) */
int sv_lu_solve(int n, double *restrict A, double *restrict b) {
  return sv_lu_solve_many(n, A, b, 1);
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

/* J X = B for nrhs <= SV_L + 1 columns of B (overwritten by X), with the structure of
 * eq. (8) (sv_newton_direction): J = [[I, C], [D, E]] with the identity on the q^d
 * columns, X2 = (E - D C)^-1 (B2 - D B1), X1 = B1 - C X2 (an LU of order SV_NZ - SV_N);
 * the dense LU of J when the block is not exactly the identity. */
static int sv_direction_many(double *J, double *B, int nrhs) {
  enum { n = SV_N, r = SV_NZ - SV_N };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      if (J[i + j * SV_NZ] != (i == j ? 1.0 : 0.0)) return sv_lu_solve_many(SV_NZ, J, B, nrhs);
  double R[r * r + 1], X[r * (SV_L + 1) + 1];
  for (int j = 0; j < r; ++j) {
    const double *Cj = J + (long)(n + j) * SV_NZ;
    const double *Ej = Cj + n;
    double *Rj = R + (long)j * r;
    for (int i = 0; i < r; ++i) Rj[i] = Ej[i];
    for (int k = 0; k < n; ++k) {
      double c = Cj[k];
      if (c != 0.0) {
        const double *Dk = J + (long)k * SV_NZ + n;
        for (int i = 0; i < r; ++i) Rj[i] -= Dk[i] * c;
      }
    }
  }
  for (int c = 0; c < nrhs; ++c) {
    const double *Bc = B + (long)c * SV_NZ;
    double *Xc = X + (long)c * r;
    for (int i = 0; i < r; ++i) Xc[i] = Bc[n + i];
    for (int k = 0; k < n; ++k) {
      double f = Bc[k];
      if (f != 0.0) {
        const double *Dk = J + (long)k * SV_NZ + n;
        for (int i = 0; i < r; ++i) Xc[i] -= Dk[i] * f;
      }
    }
  }
  if (sv_lu_solve_many(r, R, X, nrhs)) return 1;
  for (int c = 0; c < nrhs; ++c) {
    double *Bc = B + (long)c * SV_NZ;
    const double *Xc = X + (long)c * r;
    for (int k = 0; k < n; ++k) {
      double x = Bc[k];
      for (int j = 0; j < r; ++j) x -= J[k + (long)(n + j) * SV_NZ] * Xc[j];
      Bc[k] = x;
    }
    for (int i = 0; i < r; ++i) Bc[n + i] = Xc[i];
  }
  return 0;
}

/* The Newton direction: solve J x = F in place (x in F). The first SV_N rows of eq. (8),
 * q^d_{i+1} - q^d_i - h y^d_{i+1} = 0, give J = [[I, C], [D, E]] with the identity on the
 * q^d columns; then x2 = (E - D C)^-1 (F2 - D F1) and x1 = F1 - C x2, an LU of order
 * SV_NZ - SV_N instead of SV_NZ (the same step, fewer flops). If the block is not exactly
 * the identity (a residual of another form), the dense LU of J is used. One column of
 * sv_direction_many. */
static int sv_newton_direction(double *J, double *F) { return sv_direction_many(J, F, 1); }

/* ---- the bounded step solver (servoctc.solvers.Bounded; see its docstring) ---------- */

/* Cholesky A = L L^T in place (lower triangle, column-major k x k); 1 if not PD. */
static int sv_chol(int k, double *A) {
  for (int j = 0; j < k; ++j) {
    double d = A[j + j * k];
    for (int m = 0; m < j; ++m) d -= A[j + m * k] * A[j + m * k];
    if (!(d > 0.0)) return 1;
    d = sqrt(d);
    A[j + j * k] = d;
    for (int i = j + 1; i < k; ++i) {
      double s = A[i + j * k];
      for (int m = 0; m < j; ++m) s -= A[i + m * k] * A[j + m * k];
      A[i + j * k] = s / d;
    }
  }
  return 0;
}

/* x <- (L L^T)^-1 x */
static void sv_chol_solve(int k, const double *L, double *x) {
  for (int i = 0; i < k; ++i) {
    double s = x[i];
    for (int m = 0; m < i; ++m) s -= L[i + m * k] * x[m];
    x[i] = s / L[i + i * k];
  }
  for (int i = k - 1; i >= 0; --i) {
    double s = x[i];
    for (int m = i + 1; m < k; ++m) s -= L[m + i * k] * x[m];
    x[i] = s / L[i + i * k];
  }
}

/* min 1/2 e'Qe + c'e s.t. N'e <= b (k unknowns, r rows; N k x r column-major): the dual
 * active-set method of Goldfarb & Idnani, as servoctc.solvers.qp.dual_active_set.
 * Returns 0 (solved), 1 (infeasible), 2 (max_changes reached), 3 (Q not positive
 * definite: a singular condensed step). *changes is the step's
 * running total; max_changes caps this QP's own changes, as in Python. */
static int sv_dual_qp(int k, int r, const double *Q, const double *c, const double *N,
                      const double *b, double tol, int max_changes, double *e, int *changes) {
  double L[SV_L * SV_L + 1], QNA[SV_L * SV_L + 1], S[SV_L * SV_L + 1];
  double qn[SV_L + 1], rr[SV_L + 1], zd[SV_L + 1], mu[SV_L + 1];
  int act[2 * SV_L + 1], isact[2 * SV_L + 1];
  int na = 0;
  const int changes0 = *changes;
  for (int i = 0; i < k * k; ++i) L[i] = Q[i];
  if (sv_chol(k, L)) return 3;
  for (int i = 0; i < k; ++i) e[i] = -c[i];
  sv_chol_solve(k, L, e);
  for (int i = 0; i < r; ++i) isact[i] = 0;
  for (;;) {
    int p = -1;
    double best = 0.0;
    for (int i = 0; i < r; ++i) {
      if (isact[i]) continue;
      const double *ni = N + (long)i * k;
      double v = -b[i];
      for (int j = 0; j < k; ++j) v += ni[j] * e[j];
      v -= tol * (1.0 + fabs(b[i]));
      if (v > best) { best = v; p = i; }
    }
    if (p < 0) return 0;
    const double *np_ = N + (long)p * k;
    double mu_p = 0.0;
    for (;;) {
      if (*changes - changes0 >= max_changes) return 2;
      for (int j = 0; j < k; ++j) qn[j] = np_[j];
      sv_chol_solve(k, L, qn);
      for (int j = 0; j < k; ++j) zd[j] = qn[j];
      if (na > 0) {
        for (int a = 0; a < na; ++a) {
          double *col = QNA + a * k;
          const double *na_ = N + (long)act[a] * k;
          for (int j = 0; j < k; ++j) col[j] = na_[j];
          sv_chol_solve(k, L, col);
        }
        for (int a = 0; a < na; ++a) {
          const double *na_ = N + (long)act[a] * k;
          double t = 0.0;
          for (int j = 0; j < k; ++j) t += na_[j] * qn[j];
          rr[a] = t;
          for (int c2 = 0; c2 < na; ++c2) {
            double u = 0.0;
            const double *col = QNA + c2 * k;
            for (int j = 0; j < k; ++j) u += na_[j] * col[j];
            S[a + c2 * na] = u;
          }
        }
        if (sv_lu_solve(na, S, rr)) return 1;
        for (int a = 0; a < na; ++a) {
          const double *col = QNA + a * k;
          for (int j = 0; j < k; ++j) zd[j] -= col[j] * rr[a];
        }
      }
      double s = -b[p], nz = 0.0, nq = 0.0;
      for (int j = 0; j < k; ++j) { s += np_[j] * e[j]; nz += np_[j] * zd[j]; nq += np_[j] * qn[j]; }
      double t2 = nz > 1e-14 * fmax(1.0, nq) ? s / nz : INFINITY;
      double t1 = INFINITY;
      int jdrop = -1;
      for (int a = 0; a < na; ++a)
        if (rr[a] > 1e-14) {
          double ratio = mu[a] / rr[a];
          if (ratio < t1) { t1 = ratio; jdrop = a; }
        }
      if (!isfinite(t1) && !isfinite(t2)) return 1;
      double t = t1 < t2 ? t1 : t2;
      if (isfinite(t2))
        for (int j = 0; j < k; ++j) e[j] -= t * zd[j];
      for (int a = 0; a < na; ++a) mu[a] -= t * rr[a];
      mu_p += t;
      ++*changes;
      if (t2 <= t1) {
        act[na] = p; mu[na] = mu_p; ++na; isact[p] = 1;
        break;
      }
      isact[act[jdrop]] = 0;
      for (int a = jdrop; a + 1 < na; ++a) { act[a] = act[a + 1]; mu[a] = mu[a + 1]; }
      --na;
    }
  }
}

/* a step's record (its status returned): iterations, residuals (NAN: none) and the
 * active-set changes of the bounded solver's QPs */
static int sv_step_done(sv_step_info *info, int status, int iterations, double residual,
                        double residual0, int changes) {
  info->iterations = iterations;
  info->status = status;
  info->residual = residual;
  info->residual0 = residual0;
  info->active_changes = changes;
  return status;
}

/* With a redundant input set (SV_LG < SV_L) F has NF = SV_NZ - NR rows and the generated
 * J is NF x SV_NZ; the step squares it with the NR rows C dz = w that fix the increments of
 * the inputs P->free (servoctc.solvers.Bounded's docstring), and the QP's unknowns are
 * [e, w] (w scaled by P->wscale = 1/sqrt(eps)). NR = 0: the square step. */
static int sv_bnd_step(const sv_ctrl_params *P, const double *qd_i, const double *yd_i,
                       const double *q, const double *qdot, const double *p, double *z,
                       sv_step_info *info) {
  enum { U0 = 2 * SV_N, NF = 2 * SV_N + SV_LG + SV_M, NR = SV_NZ - NF };
  double F[SV_NZ + 1], J[SV_NZ * SV_NZ + 1], B[SV_NZ * (SV_L + 1) + 1];
  double Q[SV_L * SV_L + 1], c[SV_L + 1], Nr[SV_L * 2 * SV_L + 1], br[2 * SV_L + 1];
  double e[SV_L + 1], uN[SV_L + 1], WGu[SV_L * SV_L + 1];
  int iseq[SV_NZ + 1];
  const double *arg[SV_SZ_ARG];
  double *res[SV_SZ_RES];
  sv_casadi_int iw[SV_SZ_IW + 1];
  double w[SV_SZ_W + 1];
  const double h = P->h;
  const int ns = P->nsoft, nk = ns + NR;
  int changes = 0, it = 0, status = SV_MAX_ITER;
  double r = NAN, r0 = NAN, last = INFINITY;
  for (int i = 0; i < SV_N; ++i)
    if (!isfinite(q[i]) || !isfinite(qdot[i])) goto bad_input;
  for (int i = 0; i < SV_LG; ++i)
    if (!isfinite(p[i])) goto bad_input;
  if (P->nfree != NR) goto bad_input;
  for (int i = 0; i < SV_NZ; ++i) iseq[i] = 1;
  for (int j = 0; j < ns; ++j) iseq[U0 + P->soft[j]] = 0;
  arg[0] = z; arg[1] = qd_i; arg[2] = yd_i; arg[3] = q; arg[4] = qdot; arg[5] = p;
  arg[6] = P->KP; arg[7] = P->KD; arg[8] = &h; arg[9] = P->Minv; arg[10] = P->Qg;
  for (it = 0;; ++it) {
    res[0] = F; res[1] = J;
    if (sv_ctrl_FJ(arg, res, iw, w, 0)) { status = SV_EVAL_ERROR; break; }
    double full = 0.0, req = 0.0;
    for (int i = 0; i < NF; ++i) {
      double a = fabs(F[i]);
      if (!(a <= full)) full = a;
      if (iseq[i] && !(a <= req)) req = a;
    }
    r = req;
    if (it == 0) r0 = r;
    if (!isfinite(full)) { status = SV_NONFINITE; break; }
    if (full <= P->tol || (req <= P->tol && last <= P->step_tol)) {
      status = SV_OK;
      if (nk == 0) /* every servo-constraint hard: the bounds are checked at the root */
        for (int k = 0; k < SV_L; ++k) {
          double lo = P->lo[k], hi = P->hi[k], u = z[U0 + k];
          if (u > hi + P->qp_tol * (1.0 + fabs(hi)) || u < lo - P->qp_tol * (1.0 + fabs(lo)))
            status = SV_INFEASIBLE;
        }
      break;
    }
    if (it == P->max_iter) { status = SV_MAX_ITER; break; }
    if (NR > 0) { /* J (NF x NZ) -> [J; C] (NZ x NZ), column by column from the last */
      for (int j = SV_NZ - 1; j >= 0; --j) {
        memmove(J + (long)j * SV_NZ, J + (long)j * NF, sizeof(double) * NF);
        for (int i = NF; i < SV_NZ; ++i) J[(long)j * SV_NZ + i] = 0.0;
      }
      for (int a = 0; a < NR; ++a) J[(long)(U0 + P->free[a]) * SV_NZ + NF + a] = 1.0;
    }
    /* B = [F; 0], E_S, [0; I_NR]; [J; C] B' = B */
    for (int i = 0; i < SV_NZ * (nk + 1); ++i) B[i] = 0.0;
    for (int i = 0; i < NF; ++i) B[i] = F[i];
    for (int j = 0; j < ns; ++j) B[(long)(j + 1) * SV_NZ + U0 + P->soft[j]] = 1.0;
    for (int a = 0; a < NR; ++a) B[(long)(ns + 1 + a) * SV_NZ + NF + a] = 1.0;
    if (sv_direction_many(J, B, nk + 1)) { status = SV_SINGULAR; break; }
    for (int i = (ns + 1) * SV_NZ; i < (nk + 1) * SV_NZ; ++i) B[i] *= P->wscale;
    /* dz_N = -B[:,0]; G = B[:,1..]; u after the Newton step and its sensitivity Gu */
    for (int k = 0; k < SV_L; ++k) uN[k] = z[U0 + k] - B[U0 + k];
    if (nk > 0) {
      /* Q = diag(omega, 0) + eps Gu' W2 Gu, c = eps Gu' W2 (uN - uref) */
      for (int a = 0; a < nk; ++a) {
        const double *Ga = B + (long)(a + 1) * SV_NZ + U0;
        for (int k = 0; k < SV_L; ++k) WGu[k + a * SV_L] = P->W2[k] * Ga[k];
      }
      for (int a = 0; a < nk; ++a) {
        const double *Wa = WGu + a * SV_L;
        double t = 0.0;
        for (int k = 0; k < SV_L; ++k) t += Wa[k] * (uN[k] - P->uref[k]);
        c[a] = P->eps * t;
        for (int b2 = 0; b2 < nk; ++b2) {
          const double *Gb = B + (long)(b2 + 1) * SV_NZ + U0;
          double u = 0.0;
          for (int k = 0; k < SV_L; ++k) u += Gb[k] * Wa[k];
          Q[b2 + a * nk] = P->eps * u + (a == b2 && a < ns ? P->omega[a] : 0.0);
        }
      }
      /* rows: Gu_k e <= hi_k - uN_k, then -Gu_k e <= uN_k - lo_k (finite bounds only) */
      int nr = 0;
      for (int side = 0; side < 2; ++side)
        for (int k = 0; k < SV_L; ++k) {
          double bound = side == 0 ? P->hi[k] : P->lo[k];
          if (!isfinite(bound)) continue;
          double sg = side == 0 ? 1.0 : -1.0;
          for (int a = 0; a < nk; ++a) Nr[a + nr * nk] = sg * B[(long)(a + 1) * SV_NZ + U0 + k];
          br[nr] = side == 0 ? bound - uN[k] : uN[k] - bound;
          ++nr;
        }
      int qs = sv_dual_qp(nk, nr, Q, c, Nr, br, P->qp_tol, P->max_qp_changes, e, &changes);
      if (qs == 1) { status = SV_INFEASIBLE; break; }
      if (qs == 2) { status = SV_MAX_ITER; break; }
      if (qs == 3) { status = SV_SINGULAR; break; }
    }
    double step = 0.0;
    for (int i = 0; i < SV_NZ; ++i) {
      double d = -B[i];
      for (int a = 0; a < nk; ++a) d += B[(long)(a + 1) * SV_NZ + i] * e[a];
      z[i] += d;
      double ad = fabs(d);
      if (!(ad <= step)) step = ad;
    }
    last = step;
  }
  return sv_step_done(info, status, it, r, r0, changes);
bad_input:
  return sv_step_done(info, SV_BAD_INPUT, 0, NAN, NAN, 0);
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
  if (P->method == SV_METHOD_BOUNDED) return sv_bnd_step(P, qd_i, yd_i, q, qdot, p, z, info);
  if (SV_LG != SV_L) goto bad_input; /* a redundant input set: not square, no Newton */
  for (int i = 0; i < SV_N; ++i)
    if (!isfinite(q[i]) || !isfinite(qdot[i])) goto bad_input;
  for (int i = 0; i < SV_LG; ++i)
    if (!isfinite(p[i])) goto bad_input;
  arg[0] = z; arg[1] = qd_i; arg[2] = yd_i; arg[3] = q; arg[4] = qdot; arg[5] = p;
  arg[6] = P->KP; arg[7] = P->KD; arg[8] = &h; arg[9] = P->Minv; arg[10] = P->Qg;
  double r = NAN, r0 = NAN;
  int it = 0, status = SV_MAX_ITER;
  for (it = 0;; ++it) {
#ifdef SV_STRUCTURED
    /* the structured step: F for the test, then (not converged) sv_ctrl_Fdz, which gives
     * the Newton direction J^-1 F (generated, CasADi's sparse QR) in Fp */
    res[0] = F;
    if (sv_ctrl_F(arg, res, iw, w, 0)) { status = SV_EVAL_ERROR; break; }
#else
    res[0] = F; res[1] = J;
    if (P->exact ? sv_ctrl_FJ(arg, res, iw, w, 0) : sv_ctrl_F(arg, res, iw, w, 0)) {
      status = SV_EVAL_ERROR; break;
    }
#endif
    r = sv_norm_inf(SV_NZ, F);
    if (it == 0) r0 = r;
    if (!isfinite(r)) { status = SV_NONFINITE; break; }
    if (r <= P->tol && it >= P->min_iter) { status = SV_OK; break; }
    if (it == P->max_iter) { status = SV_MAX_ITER; break; }
#ifdef SV_STRUCTURED
    if (P->exact) {
      res[0] = F; res[1] = Fp;
      if (sv_ctrl_Fdz(arg, res, iw, w, 0)) { status = SV_EVAL_ERROR; break; }
      if (!isfinite(sv_norm_inf(SV_NZ, Fp))) { status = SV_SINGULAR; break; } /* zero pivot */
      for (int i = 0; i < SV_NZ; ++i) z[i] -= Fp[i];
      continue;
    }
#endif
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
  return sv_step_done(info, SV_BAD_INPUT, 0, NAN, NAN, 0);
done:
  return sv_step_done(info, status, it, r, r0, 0);
}
#endif /* SV_PLANT_ONLY */
