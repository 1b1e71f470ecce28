/* Rollout driver of the fast aircraft step (dynamics/fast_rollout.py): a chord Newton loop over
 * the one-step kernels CasADi generates above this text (fk_param, fk_res, fk_jac, fk_out).
 *
 * Per step k of a case, with I_k = (x_k, the step's other inputs at k):
 *   s = fk_param(I_k, G): every term of the step that does not depend on the Newton unknowns w
 *       (the previous interval's loads and momentum, strip geometry at the nodes, ...), and the
 *       step's guess g_k (the state's velocities); G = fk_geom(key), the terms of the FK_KEY_N
 *       entries key of input FK_KEY_IN alone (a lifting line's influence coefficients of the node
 *       joint angles), evaluated only when key differs from the last step's (bit for bit); the
 *       last 2 FK_PAIR_N^2 entries of G (a lifting line's projected influence W_t, W_n) are
 *       computed by the loop fk_influence (fast_influence.c) from fk_geom's second output;
 *   first iterate w_0: the polynomial extrapolation of the last FK_HISTORY guesses (quartic:
 *       w_0 = 5 g_k - 10 g_{k-1} + 10 g_{k-2} - 5 g_{k-3} + g_{k-4}; lower order over the first
 *       steps of a case; g_k when the residual at the extrapolated iterate is not finite).
 *       The guess's first 6 entries are the state's velocities, i.e. the previous step's solution;
 *       its further entries (unknowns the state does not carry, such as a lifting line's
 *       circulations) are replaced by the previous step's solution w_{k-1} (FK_NFREE: how many
 *       are carried), so every entry extrapolates the solutions of the last steps; a step that
 *       does not converge from there is solved once more from g_k itself (such unknowns only);
 *   Newton on R(w, s) = 0 (fk_res) with the Jacobian J = dR/dw (fk_jac) kept from its last
 *   evaluation (chord Newton, also across steps): a fresh J when there is none, or when an
 *   iteration reduces max|R| by less than the factor `kappa`; an update with a reused J that does
 *   not reduce max|R| (or makes it non-finite) is retried from the previous iterate with a
 *   fresh J.  Stop when max|R| < tol (tested on the residual alone) or the update < step_tol,
 *   at most max_iter updates.  Converged (max|R| < tol), w takes one more chord update from that
 *   last residual without evaluating it again (round-off accuracy, as after Newton's quadratic
 *   last step: the momentum invariants need it).
 *   outputs = fk_out(w, R, s) once, with the last evaluated residual R (health = [max|R|,
 *   |phi|^2]): a step that did not converge returns its last iterate with its own residual,
 *   never reported as converged.
 * Cases are independent: each starts from its own memory `mem` (zeros: no Jacobian, no previous
 * guess), so a case flown in a batch gives exactly the numbers it gives alone; passing `mem`
 * from one chunk to the next makes the result independent of the chunking.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#ifndef FK_HISTORY
#define FK_HISTORY 6  /* guesses the first iterate extrapolates (set by fast_rollout.HISTORY) */
#endif
#define FK_MEM_SIZE (FK_NW * FK_NW + FK_NW + 1 + FK_HISTORY * FK_NW + 1 + FK_NG + FK_KEY_N + 1)
/* FK_NFREE: the Newton unknowns the state carries (its velocities; set by fast_rollout.py): the
   guess's further entries come from the previous solution, kept in the last row of the history
   (rows 0 .. FK_HISTORY - 2 are guesses) */
#ifndef FK_NFREE
#define FK_NFREE 6
#endif

static int fk_lu(double* a, int* perm) {
  /* in-place LU with partial pivoting of the column-major FK_NW x FK_NW matrix a; 0 if singular */
  for (int j = 0; j < FK_NW; ++j) {
    int p = j;
    double best = fabs(a[j + j * FK_NW]);
    for (int i = j + 1; i < FK_NW; ++i) {
      double v = fabs(a[i + j * FK_NW]);
      if (v > best) { best = v; p = i; }
    }
    if (!(best > 0.0) || !isfinite(best)) return 0;
    perm[j] = p;
    if (p != j) {
      for (int c = 0; c < FK_NW; ++c) {
        double t = a[j + c * FK_NW]; a[j + c * FK_NW] = a[p + c * FK_NW]; a[p + c * FK_NW] = t;
      }
    }
    double d = a[j + j * FK_NW];
    for (int i = j + 1; i < FK_NW; ++i) {
      double l = a[i + j * FK_NW] / d;
      a[i + j * FK_NW] = l;
      for (int c = j + 1; c < FK_NW; ++c) a[i + c * FK_NW] -= l * a[j + c * FK_NW];
    }
  }
  return 1;
}

static void fk_solve(const double* lu, const int* perm, double* b) {
  for (int j = 0; j < FK_NW; ++j) {
    int p = perm[j];
    if (p != j) { double t = b[j]; b[j] = b[p]; b[p] = t; }
    for (int i = j + 1; i < FK_NW; ++i) b[i] -= lu[i + j * FK_NW] * b[j];
  }
  for (int j = FK_NW - 1; j >= 0; --j) {
    b[j] /= lu[j + j * FK_NW];
    for (int i = 0; i < j; ++i) b[i] -= lu[i + j * FK_NW] * b[j];
  }
}

static double fk_maxabs(const double* r, int n) {
  /* max |r_i|, NaN when any entry is NaN/inf */
  double m = 0.0;
  for (int i = 0; i < n; ++i) {
    if (!isfinite(r[i])) return NAN;
    double a = fabs(r[i]);
    if (a > m) m = a;
  }
  return m;
}

/* Work arrays sized for the largest kernel (sizes from the *_work functions). */
typedef struct { const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w; } fk_work_t;

#define FK_MAX_WORK(fn) do { fn(&a1, &r1, &i1, &w1); \
    a = a1 > a ? a1 : a; r = r1 > r ? r1 : r; i = i1 > i ? i1 : i; w = w1 > w ? w1 : w; } while (0)

static int fk_work_alloc(fk_work_t* wk) {
  casadi_int a = 0, r = 0, i = 0, w = 0, a1, r1, i1, w1;
  FK_MAX_WORK(fk_param_work); FK_MAX_WORK(fk_geom_work); FK_MAX_WORK(fk_res_work); FK_MAX_WORK(fk_jac_work); FK_MAX_WORK(fk_out_work);
  wk->arg = (const casadi_real**)malloc(sizeof(casadi_real*) * (a + 1));
  wk->res = (casadi_real**)malloc(sizeof(casadi_real*) * (r + 1));
  wk->iw = (casadi_int*)malloc(sizeof(casadi_int) * (i + 1));
  wk->w = (casadi_real*)malloc(sizeof(casadi_real) * (w + 1));
  return wk->arg && wk->res && wk->iw && wk->w;
}

static void fk_work_free(fk_work_t* wk) { free(wk->arg); free(wk->res); free(wk->iw); free(wk->w); }

/* One step of one case from x with the step's inputs in[i] (FK_IN_SIZE[i] each), its outputs
 * written to out[j] (FK_OUT_SIZE[j] each); the case's chord-Newton memory (lu, perm, have_lu,
 * history, have_g) is read and updated (the header above). */
static void fk_step(fk_work_t* wk, double* s, const double* x, const double* const* in, double* const* out,
                    double* lu, int* perm, double* have_lu, double* history, double* have_g, double tol,
                    double step_tol, int max_iter, double kappa, long long* st) {
  double w[FK_NW], g[FK_NW], w_prev[FK_NW], dw[FK_NW], R[FK_NW];
  const casadi_real* arg_param[FK_NIN + 2];
  casadi_real* res_out[FK_NOUT];
  /* the cached part G, its key and whether they are known: after the history (FK_MEM_SIZE) */
  double* geom = have_g + 1;
  double* key = geom + FK_NG;
  double* have_geom = key + FK_KEY_N;
  if (FK_NG > 0) {
    const double* now = in[FK_KEY_IN] + FK_KEY_OFF;
    if (*have_geom == 0.0 || memcmp(now, key, sizeof(double) * FK_KEY_N) != 0) {
      double pairs[FK_PAIR_NP + 1];
      const casadi_real* arg_geom[1] = {now};
      casadi_real* res_geom[2] = {geom, pairs};
      memcpy(wk->arg, arg_geom, sizeof(arg_geom));
      memcpy(wk->res, res_geom, sizeof(res_geom));
      fk_geom(wk->arg, wk->res, wk->iw, wk->w, 0);
      if (FK_PAIR_N > 0)  /* the W_t, W_n entries at the end of G (fast_influence.c) */
        fk_influence(pairs, geom + FK_NG - 2 * FK_PAIR_N * FK_PAIR_N, geom + FK_NG - FK_PAIR_N * FK_PAIR_N);
      memcpy(key, now, sizeof(double) * FK_KEY_N);
      *have_geom = 1.0;
    }
  }
  arg_param[0] = x;
  for (int i = 0; i < FK_NIN; ++i) arg_param[i + 1] = in[i];
  arg_param[FK_NIN + 1] = geom;
  casadi_real* res_param[2] = {s, g};
  memcpy(wk->arg, arg_param, sizeof(arg_param));
  memcpy(wk->res, res_param, sizeof(res_param));
  fk_param(wk->arg, wk->res, wk->iw, wk->w, 0);
  int fresh = 0, singular = 0;
#define FK_EVAL(with_jacobian) do { \
    wk->arg[0] = w; wk->arg[1] = s; wk->res[0] = R; \
    if (with_jacobian) { \
      wk->res[1] = lu; fk_jac(wk->arg, wk->res, wk->iw, wk->w, 0); st[0]++; \
      singular = !fk_lu(lu, perm); *have_lu = singular ? 0.0 : 1.0; fresh = 1; \
    } else { \
      fk_res(wk->arg, wk->res, wk->iw, wk->w, 0); st[1]++; fresh = 0; \
    } } while (0)
  double r;
  int known = (int)*have_g;
  double* last = history + (size_t)(FK_HISTORY - 1) * FK_NW;  /* w of the previous step */
  double g0[FK_NW];
  memcpy(g0, g, sizeof(g0));
  if (known > 0)
    for (int i = FK_NFREE; i < FK_NW; ++i) g[i] = last[i];
  if (known > 0) {
    /* the polynomial through g_k and the `known` previous guesses, at the next step:
       w_0 = sum_j (-1)^j C(n, j + 1) g_{k-j}, n = known + 1 points */
    int n = known + 1;
    double coef = 1.0;
    for (int i = 0; i < FK_NW; ++i) w[i] = 0.0;
    for (int j = 0; j < n; ++j) {
      coef = j == 0 ? (double)n : -coef * (double)(n - j) / (double)(j + 1);
      const double* gj = j == 0 ? g : history + (size_t)(j - 1) * FK_NW;
      for (int i = 0; i < FK_NW; ++i) w[i] += coef * gj[i];
    }
    FK_EVAL(*have_lu == 0.0);
    r = fk_maxabs(R, FK_NW);
    if (!isfinite(r)) { memcpy(w, g, sizeof(w)); FK_EVAL(*have_lu == 0.0); r = fk_maxabs(R, FK_NW); }
  } else {
    memcpy(w, g, sizeof(w));
    FK_EVAL(*have_lu == 0.0);
    r = fk_maxabs(R, FK_NW);
  }
  memmove(history + FK_NW, history, sizeof(double) * FK_NW * (FK_HISTORY - 2));
  memcpy(history, g, sizeof(g));
  if (known < FK_HISTORY - 1) *have_g = known + 1;
  int updates = 0, retried = 0;
newton:
  while (isfinite(r) && !(r < tol) && updates < max_iter && !singular) {
    memcpy(w_prev, w, sizeof(w));
    for (int i = 0; i < FK_NW; ++i) dw[i] = R[i];
    fk_solve(lu, perm, dw);
    for (int i = 0; i < FK_NW; ++i) w[i] -= dw[i];
    updates++; st[2]++;
    int was_fresh = fresh;
    FK_EVAL(0);
    double r_new = fk_maxabs(R, FK_NW);
    if (!was_fresh && !(r_new < r)) {
      /* the reused Jacobian did not help (or gave a non-finite residual): back to w_prev, fresh J */
      memcpy(w, w_prev, sizeof(w));
      st[3]++;
      FK_EVAL(1);
      r = fk_maxabs(R, FK_NW);
      continue;
    }
    if (!(r_new < tol) && fk_maxabs(dw, FK_NW) < step_tol) { r = r_new; break; }
    if (isfinite(r_new) && !(r_new < tol) && !(r_new <= kappa * r)) {
      FK_EVAL(1);  /* slow contraction: a fresh Jacobian at w */
      r_new = fk_maxabs(R, FK_NW);
    }
    r = r_new;
  }
  if (!(r < tol) && !retried && FK_NW > FK_NFREE && known > 0) {
    /* not converged from the extrapolated solutions: once more from the step's own guess g_k
       (unknowns the state does not carry at their guess: a lifting line's strip-theory
       circulations) with a fresh Jacobian.  A lifting line past the stall has several roots, and
       the branch the extrapolation follows can end in a fold, where no root is near. */
    retried = 1;
    memcpy(w, g0, sizeof(w));
    FK_EVAL(1);
    r = fk_maxabs(R, FK_NW);
    updates = 0;
    goto newton;
  }
#undef FK_EVAL
  if (r < tol && !singular) {
    /* converged: one more chord update from the last residual, not evaluated again (it
       takes the solution from just below tol to round-off, as Newton's quadratic last step
       does; health keeps the last evaluated residual, which bounds the returned one) */
    for (int i = 0; i < FK_NW; ++i) dw[i] = R[i];
    fk_solve(lu, perm, dw);
    for (int i = 0; i < FK_NW; ++i) w[i] -= dw[i];
  }
  memcpy(last, w, sizeof(w));
  for (int j = 0; j < FK_NOUT; ++j) res_out[j] = out[j];
  wk->arg[0] = w; wk->arg[1] = R; wk->arg[2] = s;
  memcpy(wk->res, res_out, sizeof(res_out));
  fk_out(wk->arg, wk->res, wk->iw, wk->w, 0);
}

/* n_cases x n_steps steps.  x0: n_cases x FK_NX.  inputs[i]: n_cases x n_steps x FK_IN_SIZE[i]
 * (the step's inputs after x, in order).  outputs[j]: n_cases x n_steps x FK_OUT_SIZE[j]
 * (output 0 is x_next, the next step's x).  mem: n_cases x FK_MEM_SIZE.  stats: n_cases x 4
 * (+=): Jacobian evaluations, residual evaluations, Newton updates, retried updates.
 * Returns 0, or -1 when out of memory. */
CASADI_SYMBOL_EXPORT int fk_rollout(int n_cases, int n_steps, const double* x0, const double* const* inputs,
                                    double* const* outputs, double* mem, double tol, double step_tol,
                                    int max_iter, double kappa, long long* stats) {
  fk_work_t wk;
  if (!fk_work_alloc(&wk)) { fk_work_free(&wk); return -1; }
  double* s = (double*)malloc(sizeof(double) * (FK_NS + 1));
  if (!s) { fk_work_free(&wk); return -1; }
  const double* in[FK_NIN + 1];
  double* out[FK_NOUT];
  for (int c = 0; c < n_cases; ++c) {
    double* lu = mem + (size_t)c * FK_MEM_SIZE;
    double* permd = lu + FK_NW * FK_NW;
    double* have_lu = permd + FK_NW;
    double* history = have_lu + 1;      /* g_{k-1}, g_{k-2}, ... (FK_HISTORY - 1 of them), w_{k-1} */
    double* have_g = history + FK_HISTORY * FK_NW;  /* how many guesses are known, at most FK_HISTORY - 1 */
    int perm[FK_NW];
    for (int i = 0; i < FK_NW; ++i) perm[i] = (int)permd[i];
    long long* st = stats + 4 * (size_t)c;
    for (int k = 0; k < n_steps; ++k) {
      size_t ck = (size_t)c * n_steps + k;
      const double* x = k == 0 ? x0 + (size_t)c * FK_NX : outputs[0] + (ck - 1) * FK_NX;
      for (int i = 0; i < FK_NIN; ++i) in[i] = inputs[i] + ck * FK_IN_SIZE[i];
      for (int j = 0; j < FK_NOUT; ++j) out[j] = outputs[j] + ck * FK_OUT_SIZE[j];
      fk_step(&wk, s, x, in, out, lu, perm, have_lu, history, have_g, tol, step_tol, max_iter, kappa, st);
    }
    for (int i = 0; i < FK_NW; ++i) permd[i] = (double)perm[i];
  }
  free(s);
  fk_work_free(&wk);
  return 0;
}

/* The closed loop (dynamics/controller.py): fk_rollout with the node controls made by a feedback
 * law every `period` steps instead of read from the inputs.  At a global step kg = k_start + k
 * with kg = j period, per case:
 *   y_j = x_kg + noise[j] (noise: n_cases x n_noise x FK_NX, none when NULL or j >= n_noise),
 *   kept in a ring of delay + 1 measurements; the law sees y_{max(j - delay, 0)};
 *   (c at nodes kg+1 .. kg+period, memory) = law(y, row, the reference controls at those nodes
 *   (ref: n_ref nodes from t_-1, ref_stride doubles per case, 0 when shared; the last node held
 *   beyond), memory), row = rows[min(j, n_rows - 1)] but for its first n_measured entries (what
 *   the measurement is compared with), which come from the row of the measured period,
 *   rows[min(max(j - delay, 0), n_rows - 1)].
 * The case's controller memory cmem (cmem_size doubles, set by the caller before the first step:
 * law memory n_lmem | node controls t_{jm-1} .. t_{jm+period} | ring (delay + 1) x FK_NX) carries
 * from chunk to chunk.  The step's control inputs i_prev, i_c, i_next are overwritten with the
 * flown node controls (the caller reads them back); the other inputs are read as in fk_rollout.
 * law/law_work: a CasADi-generated Function (y, row, c_ref, memory) -> (c, memory_next) and its
 * work-size function.  Returns 0, -1 when out of memory, -2 when the law fails. */
typedef int (*fk_law_t)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*fk_law_work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

CASADI_SYMBOL_EXPORT int fk_rollout_closed(int n_cases, int n_steps, const double* x0, double* const* inputs,
                                           double* const* outputs, double* mem, double tol, double step_tol,
                                           int max_iter, double kappa, long long* stats, void* law_ptr,
                                           void* law_work_ptr, int k_start, int period, int delay, int n_rows,
                                           int row_size, int n_measured, const double* rows, int n_ref,
                                           long long ref_stride,
                                           const double* ref, int n_lmem, int n_noise, const double* noise,
                                           int cmem_size, double* cmem, int i_prev, int i_c, int i_next) {
  fk_law_t law = (fk_law_t)law_ptr;
  casadi_int la = 0, lr = 0, li = 0, lw = 0;
  ((fk_law_work_t)law_work_ptr)(&la, &lr, &li, &lw);
  fk_work_t wk;
  if (!fk_work_alloc(&wk)) { fk_work_free(&wk); return -1; }
  double* s = (double*)malloc(sizeof(double) * (FK_NS + 1));
  const casadi_real** l_arg = (const casadi_real**)malloc(sizeof(casadi_real*) * (la + 4));
  casadi_real** l_res = (casadi_real**)malloc(sizeof(casadi_real*) * (lr + 2));
  casadi_int* l_iw = (casadi_int*)malloc(sizeof(casadi_int) * (li + 1));
  casadi_real* l_w = (casadi_real*)malloc(sizeof(casadi_real) * (lw + 1));
  const int nc = FK_IN_SIZE[i_c];
  double* c_ref = (double*)malloc(sizeof(double) * (size_t)nc * period);
  double* lmem_next = (double*)malloc(sizeof(double) * (n_lmem + 1));
  double* y = (double*)malloc(sizeof(double) * FK_NX);
  double* row = (double*)malloc(sizeof(double) * (row_size + 1));
  int status = 0;
  if (!s || !l_arg || !l_res || !l_iw || !l_w || !c_ref || !lmem_next || !y || !row) status = -1;
  const double* in[FK_NIN + 1];
  double* out[FK_NOUT];
  for (int c = 0; c < n_cases && status == 0; ++c) {
    double* lu = mem + (size_t)c * FK_MEM_SIZE;
    double* permd = lu + FK_NW * FK_NW;
    double* have_lu = permd + FK_NW;
    double* history = have_lu + 1;
    double* have_g = history + FK_HISTORY * FK_NW;
    double* lmem = cmem + (size_t)c * cmem_size;
    double* window = lmem + n_lmem;               /* nodes jm-1 .. jm+period, nc each */
    double* ring = window + (size_t)(period + 2) * nc;
    const double* my_ref = ref + (size_t)c * ref_stride;
    int perm[FK_NW];
    for (int i = 0; i < FK_NW; ++i) perm[i] = (int)permd[i];
    long long* st = stats + 4 * (size_t)c;
    for (int k = 0; k < n_steps; ++k) {
      size_t ck = (size_t)c * n_steps + k;
      long long kg = (long long)k_start + k;
      const double* x = k == 0 ? x0 + (size_t)c * FK_NX : outputs[0] + (ck - 1) * FK_NX;
      int o = (int)(kg % period);
      if (o == 0) {
        long long j = kg / period;
        if (j > 0) memcpy(window, window + (size_t)period * nc, sizeof(double) * 2 * nc);
        double* slot = ring + (size_t)(j % (delay + 1)) * FK_NX;
        for (int i = 0; i < FK_NX; ++i)
          slot[i] = x[i] + ((noise && j < n_noise) ? noise[((size_t)c * n_noise + j) * FK_NX + i] : 0.0);
        long long seen = j - delay > 0 ? j - delay : 0;
        memcpy(y, ring + (size_t)(seen % (delay + 1)) * FK_NX, sizeof(double) * FK_NX);
        for (int q = 1; q <= period; ++q) {
          long long node = j * period + q + 1;       /* row of node jm + q (rows from t_-1) */
          if (node > n_ref - 1) node = n_ref - 1;
          memcpy(c_ref + (size_t)(q - 1) * nc, my_ref + (size_t)node * nc, sizeof(double) * nc);
        }
        memcpy(row, rows + (size_t)(j < n_rows ? j : n_rows - 1) * row_size, sizeof(double) * row_size);
        memcpy(row, rows + (size_t)(seen < n_rows ? seen : n_rows - 1) * row_size, sizeof(double) * n_measured);
        l_arg[0] = y; l_arg[1] = row;
        l_arg[2] = c_ref; l_arg[3] = lmem;
        l_res[0] = window + 2 * (size_t)nc; l_res[1] = lmem_next;
        if (law(l_arg, l_res, l_iw, l_w, 0)) { status = -2; break; }
        memcpy(lmem, lmem_next, sizeof(double) * n_lmem);
      }
      for (int i = 0; i < FK_NIN; ++i) in[i] = inputs[i] + ck * FK_IN_SIZE[i];
      memcpy(inputs[i_prev] + ck * nc, window + (size_t)o * nc, sizeof(double) * nc);
      memcpy(inputs[i_c] + ck * nc, window + (size_t)(o + 1) * nc, sizeof(double) * nc);
      memcpy(inputs[i_next] + ck * nc, window + (size_t)(o + 2) * nc, sizeof(double) * nc);
      for (int j = 0; j < FK_NOUT; ++j) out[j] = outputs[j] + ck * FK_OUT_SIZE[j];
      fk_step(&wk, s, x, in, out, lu, perm, have_lu, history, have_g, tol, step_tol, max_iter, kappa, st);
    }
    for (int i = 0; i < FK_NW; ++i) permd[i] = (double)perm[i];
  }
  free(s); free(l_arg); free(l_res); free(l_iw); free(l_w); free(c_ref); free(lmem_next); free(y); free(row);
  fk_work_free(&wk);
  return status;
}
