/* servoctc runtime, the real loop: the closed loop of sv_simulate with a sensor (seeded
 * counter-based noise, quantisation, a delay line, a velocity filter), actuator dynamics
 * (dead time, first-order lag, rate limit, saturation) and disturbances (a generalised
 * force per row added to Q_g, payload stages), as servoctc.control.realism steps them
 * from Python: the same operations in the same order, so the same numbers bit for bit.
 * The conventions are that module's; see servoctc_rt.h. */
#include <math.h>
#include <string.h>

#include "servoctc_rt.h"

#ifndef SV_PLANT_ONLY

/* splitmix64's finaliser (servoctc.control.noise) */
static unsigned long long sv_mix(unsigned long long z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/* the k-th standard normal of the stream of key (Box-Muller, the cosine branch) */
double sv_normal(unsigned long long key, unsigned long long k) {
  const unsigned long long G = 0x9E3779B97F4A7C15ULL;
  unsigned long long b1 = sv_mix(key + (2 * k + 1) * G);
  unsigned long long b2 = sv_mix(key + (2 * k + 2) * G);
  double u1 = (double)((b1 >> 11) + 1) * 0x1.0p-53;
  double u2 = (double)(b2 >> 11) * 0x1.0p-53;
  return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

static double sv_clip(double x, double lo, double hi) { return fmin(fmax(x, lo), hi); }

/* the reading (r_i, v_i) of the true state of row i */
static void sv_read(const sv_real_params *R, long i, double h, const double *q,
                    const double *qdot, double *Rq, double *Rv) {
  double *r = Rq + i * SV_N, *rv = Rv + i * SV_N;
  const unsigned long long base = (unsigned long long)i * 2 * SV_N;
  for (int k = 0; k < SV_N; ++k) {
    double x = q[k];
    if (R->noisy && R->sq[k] > 0) x = x + R->sq[k] * sv_normal(R->key, base + k);
    if (R->quantum[k] > 0) x = R->quantum[k] * rint(x / R->quantum[k]);
    r[k] = x;
  }
  for (int k = 0; k < SV_N; ++k) {
    if (R->velocity == 0) {
      double y = qdot[k];
      if (R->noisy && R->sv[k] > 0) y = y + R->sv[k] * sv_normal(R->key, base + SV_N + k);
      rv[k] = y;
    } else if (i == 0) {
      rv[k] = qdot[k]; /* the estimate starts at the true initial velocity */
    } else {
      const double *r0 = Rq + (i - 1) * SV_N, *v0 = Rv + (i - 1) * SV_N;
      rv[k] = (R->tau_f * v0[k] + (r[k] - r0[k])) / (R->tau_f + h);
    }
  }
}

/* the actuators' output w_i for the commands in Z (row i's command is Z[i + 1]'s u) */
static void sv_actuate(const sv_real_params *R, long i, double h, const double *Z, double *W) {
  const double *u0 = Z + 2 * SV_N; /* z_0's u: the controller's initial input */
  const long src = i - R->dead;
  const double *e = src >= 0 ? Z + (src + 1) * SV_NZ + 2 * SV_N : u0;
  double *w = W + i * SV_L;
  for (int j = 0; j < SV_L; ++j) {
    const double y = i == 0 ? sv_clip(u0[j], R->lo[j], R->hi[j]) : W[(i - 1) * SV_L + j];
    const double a = R->lag[j];
    double y1 = a > 0 ? a * y + (1.0 - a) * e[j] : e[j];
    if (isfinite(R->rate[j])) y1 = y + sv_clip(y1 - y, -R->rate[j] * h, R->rate[j] * h);
    w[j] = sv_clip(y1, R->lo[j], R->hi[j]);
  }
}

long sv_simulate_real(const sv_ctrl_params *C, const sv_plant_params *P,
                      const sv_real_params *R, long i0, long i1, long N, const double *p_all,
                      double *Q, double *Qdot, double *Z, int *iters, double *resid,
                      double *tstep, double *Rq, double *Rv, double *W, sv_step_info *fail) {
  sv_step_info info;
  int changes = 0;
  const double h = C->h;
  sv_plant_params Pi = *P;
  double qg[SV_N];
  for (long i = i0; i < i1; ++i) {
    const double *zi = Z + i * SV_NZ;
    double *z1 = Z + (i + 1) * SV_NZ;
    double *q = Q + i * SV_N, *qdot = Qdot + i * SV_N;
    const double *qm = q, *vm = qdot;
    if (R && R->sense) {
      sv_read(R, i, h, q, qdot, Rq, Rv);
      const long src = i - R->delay < 0 ? 0 : i - R->delay;
      qm = Rq + src * SV_N;
      vm = Rv + src * SV_N;
    }
    memcpy(z1, zi, sizeof(double) * SV_NZ);
    double t0 = sv_monotonic_s();
    int st = sv_ctrl_step(C, zi, zi + SV_N, qm, vm, p_all + (i + 1) * SV_LG, z1, &info);
    tstep[i] = sv_monotonic_s() - t0;
    iters[i] = info.iterations;
    resid[i] = info.residual;
    changes += info.active_changes;
    if (st) { *fail = info; fail->active_changes = changes; return i; }
    const double *u = z1 + 2 * SV_N;
    if (R && R->actuate) {
      sv_actuate(R, i, h, Z, W);
      u = W + i * SV_L;
    }
    if (i < N) {
      const sv_plant_params *Pu = P;
      if (R && R->disturb) {
        const long s = R->stage[i];
        Pi.M = R->stage_M + s * SV_N * SV_N;
        Pi.Minv = R->stage_Minv + s * SV_N * SV_N;
        for (int k = 0; k < SV_N; ++k) qg[k] = R->stage_Qg[s * SV_N + k] + R->qext[i * SV_N + k];
        Pi.Qg = qg;
        Pu = &Pi;
      }
      st = sv_plant_step(Pu, q, qdot, u, h, q + SV_N, qdot + SV_N);
      if (st) {
        fail->status = st; fail->iterations = 0;
        fail->residual = NAN; fail->residual0 = NAN;
        fail->active_changes = changes;
        return i + 1;
      }
    }
  }
  fail->status = SV_OK;
  fail->active_changes = changes;
  return i1;
}

void sv_simulate_real_batch(long ncases, const sv_ctrl_params *C, const sv_plant_params *P,
                            const sv_real_params *R, long N, const double *p_all, double *Q,
                            double *Qdot, double *Z, int *iters, double *resid, double *tstep,
                            double *Rq, double *Rv, double *W, long *rows, sv_step_info *fail) {
  /* R NULL (sv_simulate_batch): no real loop, and no Rq, Rv, W */
  for (long k = 0; k < ncases; ++k) {
    const long r = k * (N + 1);
    rows[k] = sv_simulate_real(C + k, P + k, R ? R + k : NULL, 0, N + 1, N,
                               p_all + k * (N + 2) * SV_LG, Q + r * SV_N, Qdot + r * SV_N,
                               Z + k * (N + 2) * SV_NZ, iters + r, resid + r, tstep + r,
                               R ? Rq + r * SV_N : NULL, R ? Rv + r * SV_N : NULL,
                               R ? W + r * SV_L : NULL, fail + k);
  }
}
#endif /* SV_PLANT_ONLY */
