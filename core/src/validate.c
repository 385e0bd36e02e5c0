/* SPDX-License-Identifier: Apache-2.0 */
/*
 * validate.c: consistency checks of a parameter block and a solver that came
 * from outside (a host's saved FMU state, read back from bytes).  Such a copy
 * may hold any bit pattern; these checks make sure that nothing the model or
 * the integrators index by (counts, element node indices, table lengths,
 * orders, pivots) is out of range and that every number is finite, before
 * either is used.  No allocation, no I/O.
 */
#include "damperlab/damperlab.h"
#include "internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static int bad(char *msg, size_t len, const char *what) {
  if (msg && len) snprintf(msg, len, "%s", what);
  return DL_ERR_PARAM;
}

static int all_finite(const double *v, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* Structure: 1 <= n_nodes <= DL_MAX_NODES, 0 <= n_elems <= DL_MAX_ELEMS, each
 * element of a known kind between two distinct nodes, a lift table of
 * 0 .. DL_MAX_TABLE rows; every scalar, node and spec value finite.  Then the
 * derived part: finalizing a copy must succeed and (for a finalized block)
 * reproduce the block bit for bit, so no derived value (oil properties, gas
 * constants, reference masses, table slopes) can differ from what the source
 * values give.  Q is the caller's scratch block for that copy (it is large:
 * dl_params_sizeof() bytes). */
int dl_params_validate(const dl_params *P, dl_params *Q, char *msg, size_t len) {
  char buf[256], fm[200];
  int i, k;
  if (!P || !Q) return bad(msg, len, "NULL parameter block");
  if (P->n_nodes < 1 || P->n_nodes > DL_MAX_NODES) {
    snprintf(buf, sizeof buf, "node count %d is outside 1..%d", P->n_nodes, DL_MAX_NODES);
    return bad(msg, len, buf);
  }
  if (P->n_elems < 0 || P->n_elems > DL_MAX_ELEMS) {
    snprintf(buf, sizeof buf, "element count %d is outside 0..%d", P->n_elems, DL_MAX_ELEMS);
    return bad(msg, len, buf);
  }
  if (P->finalized != 0 && P->finalized != 1) return bad(msg, len, "finalized flag is neither 0 nor 1");
  if (!all_finite(P->s, DL_NSCALAR)) return bad(msg, len, "a scalar parameter is not finite");
  for (i = 0; i < P->n_nodes; ++i) {
    const dl_node *nd = &P->nodes[i];
    double v[5] = {nd->V0, nd->dVdx, nd->c_wall, nd->gas_V0, nd->gas_p0};
    if (!all_finite(v, 5) || (nd->has_gas != 0 && nd->has_gas != 1)) {
      snprintf(buf, sizeof buf, "node %d: a value is not finite or the gas flag is neither 0 nor 1", i);
      return bad(msg, len, buf);
    }
  }
  for (k = 0; k < P->n_elems; ++k) {
    const dl_elem *e = &P->elems[k];
    const dl_kind *K = dl_kind_at(e->kind);
    if (!K) {
      snprintf(buf, sizeof buf, "element %d: unknown kind %d", k, e->kind);
      return bad(msg, len, buf);
    }
    if (e->from < 0 || e->from >= P->n_nodes || e->to < 0 || e->to >= P->n_nodes || e->from == e->to) {
      snprintf(buf, sizeof buf, "element %d: node indices %d -> %d outside 0..%d", k, e->from, e->to, P->n_nodes - 1);
      return bad(msg, len, buf);
    }
    for (i = 0; i < K->n_spec; ++i)
      if (!isfinite(*K->spec_ptr((dl_elem *)e, i))) {
        snprintf(buf, sizeof buf, "element %d: spec value %s is not finite", k, K->spec_names[i]);
        return bad(msg, len, buf);
      }
    if (K->has_table) {
      const double *dp, *y;
      int n = K->table(e, &dp, &y);
      if (n < 0 || n > DL_MAX_TABLE) {
        snprintf(buf, sizeof buf, "element %d: table length %d is outside 0..%d", k, n, DL_MAX_TABLE);
        return bad(msg, len, buf);
      }
      if (!all_finite(dp, n) || !all_finite(y, n)) {
        snprintf(buf, sizeof buf, "element %d: a table value is not finite", k);
        return bad(msg, len, buf);
      }
    }
  }
  memcpy(Q, P, sizeof *Q);
  if (dl_params_finalize(Q, fm, sizeof fm)) {
    snprintf(buf, sizeof buf, "parameters rejected: %s", fm);
    return bad(msg, len, buf);
  }
  if (P->finalized) {
    Q->serial = P->serial;
    if (memcmp(Q, P, sizeof *Q) != 0) return bad(msg, len, "derived values do not follow from the parameters");
  }
  if (msg && len) msg[0] = 0;
  return DL_SUCCESS;
}

static int flag(int v) { return v == 0 || v == 1; }

/* A solver bound (or to be bound) to the block P: its state count is P's, its
 * orders, block size and pivots index within it, every flag is 0 or 1, every
 * counter non-negative and every number finite (step sizes positive,
 * tolerances in range). */
int dl_solver_validate(const dl_solver *S, const dl_params *P, char *msg, size_t len) {
  char buf[200];
  int i, n;
  if (!S || !P) return bad(msg, len, "NULL solver or parameter block");
  if (!flag(S->initialized)) return bad(msg, len, "solver: initialized flag is neither 0 nor 1");
  if (!S->initialized) return DL_SUCCESS; /* nothing in it is used before dl_solver_init */
  n = dl_state_count(P);
  if (S->n != n) {
    snprintf(buf, sizeof buf, "solver: state count %d, the parameters have %d", S->n, n);
    return bad(msg, len, buf);
  }
  if (!flag(S->cavitated) || !flag(S->cvalid) || !flag(S->have_step) || !flag(S->have_dv_prev) ||
      !flag(S->bjvalid) || !flag(S->bep_ok) || !flag(S->last.cavitation) || !flag(S->light) ||
      !flag(S->last_light) || !flag(S->nopower))
    return bad(msg, len, "solver: a flag is neither 0 nor 1");
  if (S->bq < 0 || S->bq > DL_BDF_QMAX) {
    snprintf(buf, sizeof buf, "solver: BDF order %d outside 0..%d", S->bq, DL_BDF_QMAX);
    return bad(msg, len, buf);
  }
  if (S->bqwait < 0 || S->bqwait > DL_BDF_QMAX + 1 || S->bnj < 0 || S->bnb < 0 || S->bnb > n)
    return bad(msg, len, "solver: BDF counters or block size out of range");
  for (i = 0; i < S->bnb; ++i)
    if (S->bpiv[i] < 0 || S->bpiv[i] >= S->bnb) return bad(msg, len, "solver: pivot index out of range");
  if (S->n_steps < 0 || S->n_rejected < 0 || S->n_rhs < 0 || S->n_jac < 0 || S->n_newton < 0 || S->n_lu < 0)
    return bad(msg, len, "solver: a counter is negative");
  {
#define DLV_SC(f) \
  { #f, S->f }
    const struct {
      const char *name;
      double v;
    } sc[] = {
        DLV_SC(t), DLV_SC(h), DLV_SC(h_acc), DLV_SC(err_acc), DLV_SC(rtol), DLV_SC(atol_p), DLV_SC(h_max),
        DLV_SC(x), DLV_SC(v), DLV_SC(a), DLV_SC(E_diss), DLV_SC(P_last), DLV_SC(p_min), /* cx, cv: compared only (NaN: no cache) */
        DLV_SC(dv_prev), DLV_SC(v_prev), DLV_SC(h_prev), DLV_SC(xd_end), DLV_SC(vd_end), DLV_SC(bh), DLV_SC(bgm),
        DLV_SC(bcrate)};
#undef DLV_SC
    for (i = 0; i < (int)(sizeof sc / sizeof sc[0]); ++i)
      if (!isfinite(sc[i].v)) {
        snprintf(buf, sizeof buf, "solver: %s = %g is not finite", sc[i].name, sc[i].v);
        return bad(msg, len, buf);
      }
  }
  if (!(S->h > 0) || S->h_acc < 0 || S->h_max < 0 || S->h_prev < 0 || S->bh < 0)
    return bad(msg, len, "solver: a step size is not positive");
  if (!(S->rtol > 0 && S->rtol < 1) || !(S->atol_p > 0)) return bad(msg, len, "solver: tolerances out of range");
  if (!all_finite(S->y, DL_MAX_STATES) || !all_finite(S->f, DL_MAX_STATES) || !all_finite(S->Fc, DL_MAX_STATES) ||
      !all_finite(S->Jc, DL_MAX_STATES * DL_MAX_STATES) || !all_finite(S->fxc, DL_MAX_STATES) ||
      !all_finite(S->fvc, DL_MAX_STATES) || !all_finite(S->dpdmc, DL_MAX_NODES) ||
      !all_finite(&S->bz[0][0], (DL_BDF_QMAX + 1) * DL_MAX_STATES) || !all_finite(S->btau, DL_BDF_QMAX) ||
      !all_finite(S->bep, DL_MAX_STATES) || !all_finite(S->bJ, DL_MAX_STATES * DL_MAX_STATES) ||
      !all_finite(S->bM, DL_MAX_STATES * DL_MAX_STATES) || !all_finite(S->bwd, DL_MAX_STATES) ||
      !all_finite(S->bdpdm, DL_MAX_NODES))
    return bad(msg, len, "solver: a state, rate, Jacobian or history value is not finite");
  {
    const dl_point *o = &S->last;
    /* P_diss last: a light point (last_light) leaves it, the flows and the lifts NaN */
    const double pv[] = {o->F, o->V_gas, o->z, o->F_friction, o->oil_mass, o->T, o->p_min, o->P_diss};
    if (!all_finite(pv, S->last_light ? 7 : 8) || !all_finite(o->p, DL_MAX_NODES) ||
        (!S->last_light && (!all_finite(o->lift, DL_MAX_ELEMS) || !all_finite(o->flow, DL_MAX_ELEMS))))
      return bad(msg, len, "solver: a last output is not finite");
  }
  if (msg && len) msg[0] = 0;
  return DL_SUCCESS;
}

/* The same network: node and element counts, element kinds and node indices,
 * node geometry and gas flags, lift tables; what an FMU parameter (gains,
 * scales, clearance, oil fill, preload, scalars) may change is not compared. */
int dl_params_same_network(const dl_params *A, const dl_params *B, char *msg, size_t len) {
  char buf[200];
  int i, k;
  if (!A || !B) return bad(msg, len, "NULL parameter block");
  if (A->n_nodes != B->n_nodes || A->n_elems != B->n_elems) {
    snprintf(buf, sizeof buf, "%d nodes and %d elements, expected %d and %d", A->n_nodes, A->n_elems, B->n_nodes,
             B->n_elems);
    return bad(msg, len, buf);
  }
  for (i = 0; i < A->n_nodes; ++i) {
    const dl_node *a = &A->nodes[i], *b = &B->nodes[i];
    if (a->V0 != b->V0 || a->dVdx != b->dVdx || a->c_wall != b->c_wall || a->has_gas != b->has_gas) {
      snprintf(buf, sizeof buf, "node %d differs from this FMU's", i);
      return bad(msg, len, buf);
    }
  }
  for (k = 0; k < A->n_elems; ++k) {
    const dl_elem *a = &A->elems[k], *b = &B->elems[k];
    const dl_kind *K = dl_kind_at(a->kind);
    if (a->kind != b->kind || a->from != b->from || a->to != b->to || !K) {
      snprintf(buf, sizeof buf, "element %d differs from this FMU's (kind or nodes)", k);
      return bad(msg, len, buf);
    }
    if (K->has_table) {
      const double *dpa, *ya, *dpb, *yb;
      int na = K->table(a, &dpa, &ya), nb = K->table(b, &dpb, &yb);
      if (na != nb || na < 0 || na > DL_MAX_TABLE || memcmp(dpa, dpb, (size_t)na * sizeof(double)) ||
          memcmp(ya, yb, (size_t)na * sizeof(double))) {
        snprintf(buf, sizeof buf, "element %d: lift table differs from this FMU's", k);
        return bad(msg, len, buf);
      }
    }
  }
  if (msg && len) msg[0] = 0;
  return DL_SUCCESS;
}

int dl_solver_is_initialized(const dl_solver *S) { return S && S->initialized == 1; }
