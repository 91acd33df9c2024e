/* servoctc FMU: start values, parameters and the communication step of a controller FMU
 * (the servo-constraint step of eq. 8 through the runtime's sv_ctrl_step, the reference
 * p(t) generated from the scenario) or, with SV_FMU_PLANT, of a plant FMU (the Baumgarte
 * plant of eq. 15 through sv_plant_step). Fixed text; see servoctc_fmu.h. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "servoctc_fmu.h"

void sv_fmu_start(sv_fmu_state *s) {
  memcpy(s->r, sv_fmu_real_start, sizeof s->r);
  memcpy(s->i, sv_fmu_int_start, sizeof s->i);
#ifdef SV_FMU_PLANT
  memset(s->z, 0, sizeof s->z);
#else
  memcpy(s->z, sv_fmu_z0, sizeof s->z);
#endif
  s->k = 0;
  s->t = 0.0;
  s->mode = SV_FMU_INSTANTIATED;
}

int sv_fmu_set_real(sv_fmu_state *s, unsigned vr, double v, char *msg, size_t len) {
  if (vr >= SV_FMU_NREAL) {
    snprintf(msg, len, "no Real variable has value reference %u (0..%d)", vr, SV_FMU_NREAL - 1);
    return SV_FMU_ERROR;
  }
  const char *name = sv_fmu_real_name[vr];
  switch (sv_fmu_real_kind[vr]) {
  case SV_FMU_OUTPUT:
    snprintf(msg, len, "%s is an output; it cannot be set", name);
    return SV_FMU_ERROR;
  case SV_FMU_PARAMETER:
    if (s->mode != SV_FMU_INSTANTIATED && s->mode != SV_FMU_INITIALIZATION) {
      snprintf(msg, len, "%s is a fixed parameter: set it before %sExitInitializationMode "
               "(or after %sReset)", name, SV_FMU_API, SV_FMU_API);
      return SV_FMU_ERROR;
    }
    if (!isfinite(v)) {
      snprintf(msg, len, "%s = %g is not finite", name, v);
      return SV_FMU_ERROR;
    }
    break;
  case SV_FMU_COMPILED:
    if (v != sv_fmu_real_start[vr]) {
      snprintf(msg, len, "%s = %.17g is compiled into this FMU; it cannot be set to %.17g "
               "(export the scenario again with the value you want)", name,
               sv_fmu_real_start[vr], v);
      return SV_FMU_ERROR;
    }
    break;
  default:
    break;
  }
  s->r[vr] = v;
  return SV_FMU_OK;
}

/* time t matches the instance's time expected (within SV_FMU_TIME_TOL of the step H) */
static int sv_fmu_check_time(const sv_fmu_state *s, double expected, double t, double H,
                             char *msg, size_t len) {
  if (!(fabs(t - expected) <= SV_FMU_TIME_TOL * H)) {
    snprintf(msg, len, "%s at t = %.17g s, but the FMU is at t = %.17g s (after %ld steps)",
             SV_FMU_DOSTEP, t, expected, s->k);
    return SV_FMU_ERROR;
  }
  return SV_FMU_OK;
}

#ifndef SV_FMU_PLANT
/* ---- the controller ------------------------------------------------------------------ */

void sv_fmu_setup(sv_fmu_params *m, const sv_fmu_state *s) {
  sv_fmu_default_params(&m->P);
  memcpy(m->KP, m->P.KP, sizeof m->KP);
  memcpy(m->KD, m->P.KD, sizeof m->KD);
#if SV_FMU_VR_KP >= 0
  for (int j = 0; j < SV_N; ++j) { /* diagonal gains: the parameters KP_<coord>, KD_<coord> */
    m->KP[j + j * SV_N] = s->r[SV_FMU_VR_KP + j];
    m->KD[j + j * SV_N] = s->r[SV_FMU_VR_KD + j];
  }
#else
  (void)s;
#endif
  m->P.KP = m->KP;
  m->P.KD = m->KD;
}

/* p(t), generated from the scenario's reference */
static int sv_fmu_reference(double t, double *p) {
  const double *arg[SV_SZ_ARG + 1];
  double *res[SV_SZ_RES + 1];
  sv_casadi_int iw[SV_SZ_IW + 1];
  double w[SV_SZ_W + 1];
  arg[0] = &t;
  res[0] = p;
  return sv_reference(arg, res, iw, w, 0);
}

/* max |phi(q)| over the geometric constraints (0 without any) */
static double sv_fmu_max_phi(const double *q) {
#if SV_M > 0
  const double *arg[SV_SZ_ARG + 1];
  double *res[SV_SZ_RES + 1];
  sv_casadi_int iw[SV_SZ_IW + 1];
  double w[SV_SZ_W + 1], phi[SV_M];
  arg[0] = q;
  res[0] = phi;
  if (sv_phi(arg, res, iw, w, 0)) return NAN;
  double r = 0.0;
  for (int j = 0; j < SV_M; ++j) {
    double a = fabs(phi[j]);
    if (!(a <= r)) r = a;
  }
  return r;
#else
  (void)q;
  return 0.0;
#endif
}

/* "['a', 'b']": the names whose value is not finite (as Python prints a list) */
static void sv_fmu_bad_names(const double *v, const char *const *names, int n, char *out,
                             size_t len) {
  size_t used = (size_t)snprintf(out, len, "[");
  int first = 1;
  for (int j = 0; j < n && used < len; ++j)
    if (!isfinite(v[j])) {
      used += (size_t)snprintf(out + used, len - used, "%s'%s'", first ? "" : ", ", names[j]);
      first = 0;
    }
  if (used < len) snprintf(out + used, len - used, "]");
}

/* the one-line message of a failed step, as servoctc's Python controller words it
 * (servoctc.control.diagnostics.step_failure, bounded_failure; ModelError of a measurement
 * or reference that is not finite) */
static void sv_fmu_failure(const sv_ctrl_params *P, const sv_step_info *info, double t_next,
                           const double *q, const double *qdot, const double *p, char *msg,
                           size_t len) {
  const int st = info->status;
  const char *solver = SV_FMU_SOLVER; /* the solver's label, as the Python error names it */
  char names[512];
  if (st == SV_BAD_INPUT) {
    char label[64];
    const double *v = q;
    const char *const *nm = sv_fmu_coordinate;
    int n = SV_N;
    snprintf(label, sizeof label, "measured q");
    for (int j = 0; j < SV_N; ++j)
      if (!isfinite(q[j])) goto found;
    v = qdot;
    snprintf(label, sizeof label, "measured qdot");
    for (int j = 0; j < SV_N; ++j)
      if (!isfinite(qdot[j])) goto found;
    v = p;
    nm = sv_fmu_output;
    n = SV_LG;
    snprintf(label, sizeof label, "reference p(t = %.6g s)", t_next);
  found:
    sv_fmu_bad_names(v, nm, n, names, sizeof names);
    snprintf(msg, len, "%s is not finite for %s; check the measurement or the reference", label,
             names);
    return;
  }
  if (st == SV_INFEASIBLE) { /* only a solver with bounds reports it */
    snprintf(msg, len, "bounded step found no solution at t = %.6g s (iteration %d): %s; %s",
             t_next, info->iterations, sv_fmu_status_text[st][0], sv_fmu_status_text[st][2]);
    return;
  }
  if (st <= 0 || st >= SV_FMU_NSTATUS || st == SV_EVAL_ERROR || st == SV_PLANT_NONFINITE ||
      st == SV_PLANT_SINGULAR) {
    snprintf(msg, len, "%s failed at t = %.6g s: the generated code reported status %d; rerun "
             "with backend='vm' and report the case", solver, t_next, st);
    return;
  }
  char what[256];
  const char *hint = sv_fmu_status_text[st][2], *settle = 0;
  const double res = info->residual, res0 = info->residual0, tol = P->tol;
  snprintf(what, sizeof what, "%s", sv_fmu_status_text[st][0]);
  if (st == SV_MAX_ITER && isfinite(res) && res <= tol) {
    snprintf(what, sizeof what, "residual %.3g is within tol %g, but the iterate still moved "
             "after max_iter updates", res, tol);
    settle = "a released soft servo-constraint converges slowly: increase max_iter or relax "
             "the solver's step_tol";
  } else if (st == SV_MAX_ITER) {
    snprintf(what, sizeof what, "residual %.3g > tol %g", res, tol);
  }
  char why[320];
  const double off = sv_fmu_max_phi(q);
  if (off > SV_FMU_OFF_CONSTRAINTS) {
    snprintf(why, sizeof why, "the measured state is already far off the geometric constraints "
             "(max |phi| = %.3g): the closed loop diverged before this step; check the gains, "
             "the step h, the model, and whether the outputs have stable internal dynamics",
             off);
    hint = why;
  } else if (isfinite(res) && res > SV_FMU_RESIDUAL_GROWTH * fmax(res0, tol)) {
    snprintf(why, sizeof why, "the iteration diverged (residual grew from %.3g); reduce the "
             "step h or check the gains", res0);
    hint = why;
  } else if (settle) {
    hint = settle;
  }
  snprintf(msg, len, "%s %s at t = %.6g s after %d iterations: %s; %s", solver,
           sv_fmu_status_text[st][1], t_next, info->iterations, what, hint);
}

int sv_fmu_step(const sv_fmu_params *m, sv_fmu_state *s, double t, double H, char *msg,
                size_t len) {
  const double h = m->P.h;
  if (!(fabs(H - h) <= SV_FMU_TIME_TOL * h)) {
    snprintf(msg, len, "%s with step size %.17g s: this controller steps h = %.17g s, "
             "compiled in (export the scenario again for another h)", SV_FMU_DOSTEP, H, h);
    return SV_FMU_ERROR;
  }
  if (sv_fmu_check_time(s, (double)s->k * h, t, h, msg, len)) return SV_FMU_ERROR;
  const double t_next = (double)(s->k + 1) * h; /* the run's t_{i+1} = (i + 1) h */
  double p[SV_LG + 1], z[SV_NZ], qd[SV_N], yd[SV_N];
  const double *q = s->r + SV_FMU_VR_Q, *qdot = s->r + SV_FMU_VR_QDOT;
  sv_step_info info;
  if (sv_fmu_reference(t_next, p)) {
    snprintf(msg, len, "the generated reference failed at t = %.6g s", t_next);
    return SV_FMU_ERROR;
  }
  memcpy(qd, s->z, sizeof qd);
  memcpy(yd, s->z + SV_N, sizeof yd);
  memcpy(z, s->z, sizeof z);
  int st = sv_ctrl_step(&m->P, qd, yd, q, qdot, p, z, &info);
  s->i[SV_FMU_VR_NEWTON_ITERS] = info.iterations;
  s->i[SV_FMU_VR_STATUS] = st;
  if (st != SV_OK) { /* z_k, u and the time stay as they were: the master may retry */
    sv_fmu_failure(&m->P, &info, t_next, q, qdot, p, msg, len);
    return SV_FMU_DISCARD;
  }
  memcpy(s->z, z, sizeof z);
  memcpy(s->r + SV_FMU_VR_U, z + 2 * SV_N, sizeof(double) * SV_L);
  s->k += 1;
  s->t = t_next;
  return SV_FMU_OK;
}

#else
/* ---- the plant ----------------------------------------------------------------------- */

void sv_fmu_setup(sv_fmu_params *m, const sv_fmu_state *s) {
  sv_fmu_default_params(&m->P);
  m->P.alpha = s->r[SV_FMU_VR_ALPHA];
  m->P.beta = s->r[SV_FMU_VR_BETA];
}

/* phi(q) into the outputs phi_<i> */
static int sv_fmu_phi(sv_fmu_state *s) {
#if SV_M > 0
  const double *arg[SV_SZ_ARG + 1];
  double *res[SV_SZ_RES + 1];
  sv_casadi_int iw[SV_SZ_IW + 1];
  double w[SV_SZ_W + 1];
  arg[0] = s->r + SV_FMU_VR_Q;
  res[0] = s->r + SV_FMU_VR_PHI;
  return sv_phi(arg, res, iw, w, 0);
#else
  (void)s;
  return 0;
#endif
}

int sv_fmu_step(const sv_fmu_params *m, sv_fmu_state *s, double t, double H, char *msg,
                size_t len) {
  if (!(H > 0.0) || !isfinite(H)) {
    snprintf(msg, len, "%s with step size %g s; expected a positive step", SV_FMU_DOSTEP, H);
    return SV_FMU_ERROR;
  }
  if (sv_fmu_check_time(s, s->t, t, H, msg, len)) return SV_FMU_ERROR;
  double q[SV_N], qdot[SV_N];
  int st = sv_plant_step(&m->P, s->r + SV_FMU_VR_Q, s->r + SV_FMU_VR_QDOT, s->r + SV_FMU_VR_U,
                         H, q, qdot);
  if (st != SV_OK) { /* the state stays as it was */
    int code = (st == SV_PLANT_SINGULAR) ? st : SV_PLANT_NONFINITE;
    snprintf(msg, len, "at t = %.6g s: %s; the closed loop is unstable (check the gains, the "
             "step h and the Baumgarte parameters)", t + H, sv_fmu_status_text[code][0]);
    return SV_FMU_DISCARD;
  }
  memcpy(s->r + SV_FMU_VR_Q, q, sizeof q);
  memcpy(s->r + SV_FMU_VR_QDOT, qdot, sizeof qdot);
  if (sv_fmu_phi(s)) {
    snprintf(msg, len, "the generated constraint function phi(q) failed at t = %.6g s", t + H);
    return SV_FMU_ERROR;
  }
  s->k += 1;
  s->t = t + H;
  return SV_FMU_OK;
}
#endif
