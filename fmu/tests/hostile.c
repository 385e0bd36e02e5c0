/* SPDX-License-Identifier: Apache-2.0 */
/*
 * hostile.c: a hostile FMI 2 host.  It corrupts a saved FMU state word by word
 * and checks that the FMU refuses each corrupted state with fmi2Error, or takes
 * it and gives finite results, and never crashes.  Also: a double
 * fmi2FreeFMUstate, a state of another instance and of another kind.
 *
 *   hostile LIB.so RESOURCE_URI GUID cs|me [FIRST_WORD END_WORD ...]
 *
 * The state is serialized mid-run (8 mm @ 30 Hz sine, 1 ms steps); every
 * 32-bit word in the ranges [FIRST_WORD, END_WORD) of the serialized bytes
 * (default: all of them)
 * is set to each of: its bits flipped (x ^ 0xffffffff), one bit flipped
 * (x ^ 1 << (w % 32)), 0x7fffffff and 0xffffffff (-1).  Each corrupted copy is
 * tried twice: as it is (the checksum must catch it) and with the checksum
 * recomputed (word 7: FNV-1a 32 over words 0..6 and the payload, dl_fmu.h), so
 * that the field validation behind the checksum is exercised too.  A trial
 * deserializes, sets the state and takes five steps (cs: doStep; me: explicit
 * Euler through setTime / setContinuousStates / getDerivatives), reading F.
 * It prints "words N" (the state's size) and
 * "tried N refused N accepted_finite N crash 0"; a crash (SIGSEGV,
 * SIGBUS, SIGFPE, SIGABRT) prints the word being tried and exits with 3.
 */
#include <dlfcn.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define GET(name) \
  name##TYPE *name = (name##TYPE *)dlsym(h, #name); \
  if (!name) { \
    fprintf(stderr, "missing %s\n", #name); \
    return 2; \
  }

static void logger(fmi2ComponentEnvironment env, fmi2String inst, fmi2Status st, fmi2String cat, fmi2String msg, ...) {
  (void)env;
  (void)inst;
  (void)cat;
  if (getenv("HOSTILE_VERBOSE")) fprintf(stderr, "[%d] %s\n", (int)st, msg);
}

static volatile long cur_word = -1;
static volatile int cur_kind = -1, cur_resigned = 0;

static void on_crash(int sig) {
  char b[160];
  int n = snprintf(b, sizeof b, "CRASH signal %d at word %ld corruption %d resigned %d\n", sig, cur_word, cur_kind,
                   cur_resigned);
  if (write(2, b, (size_t)n) < 0) _exit(3);
  _exit(3);
}

static unsigned fnv(const unsigned char *p, size_t n, unsigned h) {
  size_t i;
  for (i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 16777619u;
  }
  return h;
}

static void resign(unsigned char *b, size_t sz) {
  unsigned h = fnv(b, 28, 2166136261u);
  h = fnv(b + 32, sz - 32, h);
  b[28] = (unsigned char)h;
  b[29] = (unsigned char)(h >> 8);
  b[30] = (unsigned char)(h >> 16);
  b[31] = (unsigned char)(h >> 24);
}

int main(int argc, char **argv) {
  void *h;
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  const fmi2ValueReference vin[2] = {1, 2}, vF = 10;
  const fmi2Integer ord[2] = {1, 1};
  const double A = 8e-3, w = 2 * M_PI * 30.0, dt = 1e-3;
  int me, k, range, fails = 0;
  long first, end, word, nwords = 0, tried = 0, refused = 0, accepted = 0;
  if (argc < 5) {
    fprintf(stderr, "usage: hostile LIB URI GUID cs|me [FIRST END ...]\n");
    return 2;
  }
  me = strcmp(argv[4], "me") == 0;
  signal(SIGSEGV, on_crash);
  signal(SIGBUS, on_crash);
  signal(SIGFPE, on_crash);
  signal(SIGABRT, on_crash);
  h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!h) {
    fprintf(stderr, "%s\n", dlerror());
    return 2;
  }
  {
    GET(fmi2Instantiate)
    GET(fmi2FreeInstance)
    GET(fmi2SetupExperiment)
    GET(fmi2EnterInitializationMode)
    GET(fmi2ExitInitializationMode)
    GET(fmi2SetReal)
    GET(fmi2GetReal)
    GET(fmi2DoStep)
    GET(fmi2SetRealInputDerivatives)
    GET(fmi2GetFMUstate)
    GET(fmi2SetFMUstate)
    GET(fmi2FreeFMUstate)
    GET(fmi2SerializedFMUstateSize)
    GET(fmi2SerializeFMUstate)
    GET(fmi2DeSerializeFMUstate)
    GET(fmi2Terminate)
    GET(fmi2EnterContinuousTimeMode)
    GET(fmi2SetTime)
    GET(fmi2SetContinuousStates)
    GET(fmi2GetContinuousStates)
    GET(fmi2GetDerivatives)
    fmi2Component c, c2, cx;
    fmi2FMUstate good = NULL, st = NULL, other = NULL;
    size_t sz = 0;
    unsigned char *ref, *bad;
    int nx = 0;
    double y[16], dy[16], t_mid;
    const char *iname = "hostile";

/* one run of five steps from the instance's current state; 0 ok (F finite), 1 error */
#define INPUTS(tk) double u_[2] = {A * sin(w * (tk)), A * w * cos(w * (tk))}, du_[2] = {A * w * cos(w * (tk)), -A * w * w * sin(w * (tk))}
    c = fmi2Instantiate(iname, me ? fmi2ModelExchange : fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False, fmi2False);
    c2 = fmi2Instantiate("other", me ? fmi2ModelExchange : fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False, fmi2False);
    cx = fmi2Instantiate("otherkind", me ? fmi2CoSimulation : fmi2ModelExchange, argv[3], argv[2], &cb, fmi2False, fmi2False);
    if (!c || !c2 || !cx) {
      fprintf(stderr, "instantiate failed\n");
      return 1;
    }
    {
      fmi2Component all[3] = {c, c2, cx};
      for (k = 0; k < 3; ++k) {
        fmi2SetupExperiment(all[k], fmi2False, 0, 0.0, fmi2False, 0);
        fmi2EnterInitializationMode(all[k]);
        fmi2ExitInitializationMode(all[k]);
      }
    }
    if (me) {
      fmi2EnterContinuousTimeMode(c);
      for (nx = 1; nx < 16; ++nx)
        if (fmi2GetContinuousStates(c, y, (size_t)nx) == fmi2OK) break;
      if (nx >= 16) {
        fprintf(stderr, "no state count found\n");
        return 1;
      }
    }
    /* run to mid-run: 50 steps of 1 ms */
    for (k = 0; k < 50; ++k) {
      double tk = k * dt;
      INPUTS(tk);
      fmi2SetReal(c, vin, 2, u_);
      if (me) {
        int i;
        fmi2SetTime(c, tk);
        fmi2GetContinuousStates(c, y, (size_t)nx);
        if (fmi2GetDerivatives(c, dy, (size_t)nx) != fmi2OK) {
          fprintf(stderr, "derivatives failed\n");
          return 1;
        }
        for (i = 0; i < nx; ++i) y[i] += 0.02 * dt * dy[i]; /* small steps: the run only has to reach a live state */
        fmi2SetContinuousStates(c, y, (size_t)nx);
      } else {
        fmi2SetRealInputDerivatives(c, vin, 2, ord, du_);
        if (fmi2DoStep(c, tk, dt, fmi2True) != fmi2OK) {
          fprintf(stderr, "doStep failed\n");
          return 1;
        }
      }
    }
    t_mid = 50 * dt;
    fmi2GetFMUstate(c, &good);
    fmi2SerializedFMUstateSize(c, good, &sz);
    ref = (unsigned char *)malloc(sz);
    bad = (unsigned char *)malloc(sz);
    nwords = (long)(sz / 4);
    if (!ref || !bad || fmi2SerializeFMUstate(c, good, (fmi2Byte *)ref, sz) != fmi2OK) {
      fprintf(stderr, "serialize failed\n");
      return 1;
    }

    /* the lifecycle abuses: each must be an error, not a crash */
    fmi2GetFMUstate(c2, &other);
    if (fmi2SetFMUstate(c, other) != fmi2Error) {
      fprintf(stderr, "a state of another instance was set\n");
      fails++;
    }
    if (fmi2FreeFMUstate(c, &other) != fmi2Error) {
      fprintf(stderr, "a state of another instance was freed\n");
      fails++;
    }
    if (fmi2FreeFMUstate(c2, &other) != fmi2OK) fails++;
    {
      fmi2FMUstate dup = NULL, keep;
      fmi2GetFMUstate(c, &dup);
      keep = dup;
      if (fmi2FreeFMUstate(c, &dup) != fmi2OK) fails++;
      dup = keep; /* the host kept a copy of the freed pointer */
      if (fmi2FreeFMUstate(c, &dup) != fmi2Error) {
        fprintf(stderr, "a double FreeFMUstate was accepted\n");
        fails++;
      }
      if (fmi2SetFMUstate(c, keep) != fmi2Error) {
        fprintf(stderr, "a freed state was set\n");
        fails++;
      }
    }
    {
      fmi2FMUstate s3 = NULL;
      if (fmi2DeSerializeFMUstate(cx, (const fmi2Byte *)ref, sz, &s3) != fmi2Error) {
        fprintf(stderr, "a state of the other kind was deserialized\n");
        fails++;
      }
    }

    for (range = 5; range == 5 || range + 1 < argc; range += 2) {
      first = argc > range ? atol(argv[range]) : 0;
      end = argc > range + 1 ? atol(argv[range + 1]) : (long)(sz / 4);
      if (end > (long)(sz / 4)) end = (long)(sz / 4);
      for (word = first; word < end; ++word) {
        int kind, rs;
        unsigned orig;
        memcpy(&orig, ref + 4 * word, 4);
        for (kind = 0; kind < 4; ++kind) {
          unsigned nv = kind == 0 ? ~orig : kind == 1 ? orig ^ (1u << (word % 32))
                                        : kind == 2   ? 0x7fffffffu
                                                      : 0xffffffffu;
          if (nv == orig) continue; /* no corruption */
          for (rs = 0; rs < 2; ++rs) {
            int ok = 1;
            double F = 0;
            cur_word = word;
            cur_kind = kind;
            cur_resigned = rs;
            memcpy(bad, ref, sz);
            memcpy(bad + 4 * word, &nv, 4);
            if (rs) {
              if (word == 7) continue; /* the checksum word itself */
              resign(bad, sz);
            }
            ++tried;
            if (fmi2DeSerializeFMUstate(c, (const fmi2Byte *)bad, sz, &st) != fmi2OK) {
              ++refused;
              continue;
            }
            if (!rs) {
              fprintf(stderr, "word %ld: a corrupted state passed the checksum\n", word);
              fails++;
            }
            if (fmi2SetFMUstate(c, st) != fmi2OK) ok = 0;
            for (k = 0; ok && k < 5; ++k) {
              double tk = t_mid + k * dt;
              INPUTS(tk);
              if (fmi2SetReal(c, vin, 2, u_) != fmi2OK) {
                ok = 0;
                break;
              }
              if (me) {
                int i;
                if (fmi2SetTime(c, tk) != fmi2OK || fmi2GetContinuousStates(c, y, (size_t)nx) != fmi2OK ||
                    fmi2GetDerivatives(c, dy, (size_t)nx) != fmi2OK) {
                  ok = 0;
                  break;
                }
                for (i = 0; i < nx; ++i) y[i] += 0.02 * dt * dy[i];
                if (fmi2SetContinuousStates(c, y, (size_t)nx) != fmi2OK) {
                  ok = 0;
                  break;
                }
              } else {
                if (fmi2SetRealInputDerivatives(c, vin, 2, ord, du_) != fmi2OK ||
                    fmi2DoStep(c, tk, dt, fmi2True) != fmi2OK) {
                  ok = 0;
                  break;
                }
              }
              if (fmi2GetReal(c, &vF, 1, &F) != fmi2OK) {
                ok = 0;
                break;
              }
              if (!isfinite(F)) {
                fprintf(stderr, "word %ld: F not finite with fmi2OK\n", word);
                fails++;
                ok = 0;
              }
            }
            if (ok) ++accepted;
            else ++refused;
            if (fmi2SetFMUstate(c, good) != fmi2OK) {
              fprintf(stderr, "word %ld: the good state is refused\n", word);
              fails++;
            }
          }
        }
      }
    }
    cur_word = -1;
    fmi2FreeFMUstate(c, &st);
    fmi2FreeFMUstate(c, &good);
    free(ref);
    free(bad);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    fmi2FreeInstance(c2);
    fmi2FreeInstance(cx);
  }
  dlclose(h);
  printf("words %ld\ntried %ld refused %ld accepted_finite %ld crash 0\nfails %d\n", nwords, tried, refused, accepted, fails);
  return fails ? 1 : 0;
}
