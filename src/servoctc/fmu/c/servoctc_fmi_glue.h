/* servoctc FMU: the code the FMI 2.0 and 3.0 APIs share (included by servoctc_fmi2.c and
 * servoctc_fmi3.c, once each, after their instance type). Fixed text.
 *
 * The including file defines first:
 *   SV_STATUS, SV_OK, SV_DISCARD, SV_ERROR   its API's status type and values
 *   sv_inst         its instance type: a struct with the members s (sv_fmu_state),
 *                   m (sv_fmu_params) and logging (int)
 *   SV_HANDLE       the name of the API functions' instance argument (c, instance)
 *   SV_SAVED_TAG    the tag of its saved states
 * and, before including, the functions
 *   static void sv_emit_text(sv_inst *f, SV_STATUS status, const char *category,
 *                            const char *text)   hand a message to the environment's logger
 *   static void *sv_alloc(sv_inst *f, size_t size)    zeroed memory for a saved state
 *   static void sv_release(sv_inst *f, void *p)
 * Everything here is static: each API is its own translation unit. */
#ifndef SERVOCTC_FMI_GLUE_H
#define SERVOCTC_FMI_GLUE_H

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "servoctc_fmu.h"

/* ---- logging ------------------------------------------------------------------------- */

/* a message formatted as printf does; OK messages only with the logging on (errors and
 * discards: always) */
static void sv_log(sv_inst *f, SV_STATUS status, const char *category, const char *fmt, ...) {
  char buf[1024];
  va_list ap;
  if (!f) return;
  if (status == SV_OK && !f->logging) return;
  va_start(ap, fmt);
  vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  sv_emit_text(f, status, category, buf);
}

/* an error: logged as "fn: why" */
static SV_STATUS sv_fail(sv_inst *f, const char *fn, const char *why) {
  sv_log(f, SV_ERROR, "logStatusError", "%s: %s", fn, why);
  return SV_ERROR;
}

/* ---- the states the instance may take a call in ---------------------------------------- */

#define SV_M_(x) (1 << (x))
#define SV_ANY_BUT_FAILED                                                                     \
  (SV_M_(SV_FMU_INSTANTIATED) | SV_M_(SV_FMU_INITIALIZATION) | SV_M_(SV_FMU_STEPPING) |       \
   SV_M_(SV_FMU_TERMINATED))
/* return SV_ERROR for no instance, and log it for a call the instance's mode does not
 * allow (modes: a mask of SV_M_(mode)) */
#define SV_CHECK(fn, modes)                                                                   \
  do {                                                                                        \
    if (!SV_HANDLE) return SV_ERROR;                                                          \
    if (!((1 << f->s.mode) & (modes)))                                                        \
      return sv_fail(f, fn, "not allowed in this state of the instance");                    \
  } while (0)

/* ---- a communication step ---------------------------------------------------------------- */

/* sv_fmu_step: SV_DISCARD (the state unchanged) logs why, SV_ERROR logs "fn: why" */
static SV_STATUS sv_do_step(sv_inst *f, const char *fn, double t, double H) {
  char msg[1024];
  int r = sv_fmu_step(&f->m, &f->s, t, H, msg, sizeof msg);
  if (r == SV_FMU_DISCARD) {
    sv_log(f, SV_DISCARD, "logStatusDiscard", "%s", msg);
    return SV_DISCARD;
  }
  if (r != SV_FMU_OK) return sv_fail(f, fn, msg);
  return SV_OK;
}

/* ---- the FMU state ----------------------------------------------------------------------- */

/* a saved state: a tag, then the state */
typedef struct {
  unsigned long tag;
  sv_fmu_state s;
} sv_fmu_saved;

/* the serialized state: this FMU's GUID, then the saved state */
#define SV_SERIALIZED_SIZE (sizeof(sv_fmu_saved) + sizeof(SV_FMU_GUID))

/* save the state into *state (allocated if NULL) */
static SV_STATUS sv_state_get(sv_inst *f, const char *fn, void **state) {
  sv_fmu_saved *saved = (sv_fmu_saved *)*state;
  if (!saved) {
    saved = (sv_fmu_saved *)sv_alloc(f, sizeof(sv_fmu_saved));
    if (!saved) return sv_fail(f, fn, "out of memory");
  }
  saved->tag = SV_SAVED_TAG;
  saved->s = f->s;
  *state = saved;
  return SV_OK;
}

static SV_STATUS sv_state_set(sv_inst *f, const char *fn, const void *state) {
  const sv_fmu_saved *saved = (const sv_fmu_saved *)state;
  if (!saved || saved->tag != SV_SAVED_TAG) return sv_fail(f, fn, "not a state of this FMU");
  f->s = saved->s;
  sv_fmu_setup(&f->m, &f->s);
  return SV_OK;
}

static void sv_state_free(sv_inst *f, void **state) {
  if (state && *state) {
    sv_release(f, *state);
    *state = NULL;
  }
}

static SV_STATUS sv_state_serialize(sv_inst *f, const char *fn, const void *state, void *buf,
                                    size_t size) {
  const sv_fmu_saved *saved = (const sv_fmu_saved *)state;
  if (!saved || saved->tag != SV_SAVED_TAG) return sv_fail(f, fn, "not a state of this FMU");
  if (size < SV_SERIALIZED_SIZE) return sv_fail(f, fn, "buffer too small");
  memcpy(buf, SV_FMU_GUID, sizeof(SV_FMU_GUID));
  memcpy((char *)buf + sizeof(SV_FMU_GUID), saved, sizeof(sv_fmu_saved));
  return SV_OK;
}

static SV_STATUS sv_state_deserialize(sv_inst *f, const char *fn, const void *buf, size_t size,
                                      void **state) {
  if (size != SV_SERIALIZED_SIZE || memcmp(buf, SV_FMU_GUID, sizeof(SV_FMU_GUID)) != 0)
    return sv_fail(f, fn, "not a serialized state of this FMU");
  sv_fmu_saved *saved = (sv_fmu_saved *)*state;
  if (!saved) {
    saved = (sv_fmu_saved *)sv_alloc(f, sizeof(sv_fmu_saved));
    if (!saved) return sv_fail(f, fn, "out of memory");
  }
  memcpy(saved, (const char *)buf + sizeof(SV_FMU_GUID), sizeof(sv_fmu_saved));
  *state = saved;
  return SV_OK;
}

#endif
