/* The lifting line's projected influence (dynamics/lifting_line.py: influence_matrices with
 * projected_influence, formulation "three_quarter", a constant trailing direction u) as one loop
 * over the pairs (control point i, horseshoe j), for the fast rollout's cached geometry
 * (dynamics/fast_rollout.py).  FK_PAIR_N horseshoes; p = lifting_line.pair_inputs: X, t, n, A, B
 * (3 x N row-major), |B - A|^2 (N), delta^2 (N), the legs' core (N x N, row i), u (3).
 * Every operation is that of the SX expressions, in their order (compiled without contraction
 * into fused multiply-adds), so the numbers are the CasADi VM's:
 *   r1 = X_i - A_j, r2 = X_i - B_j, |r| = sqrt(r.r + core^2),
 *   v_seg = (r1 x r2) (|r1| + |r2|) / (4 pi (|r1||r2| (|r1||r2| + r1.r2) + delta^2 |B - A|^2)),
 *   v_leg(r) = (u x r) / (4 pi (|r| (|r| - u.r) + core^2)),  v = (v_seg + v_leg(r2)) - v_leg(r1),
 *   W_t[i j] = t_i . v, W_n[i j] = n_i . v (row-major, i * N + j). */
#include <math.h>

#if FK_PAIR_N > 0
static inline void fk_leg(const double* u, double r0, double r1, double r2, double rr, double core2, double* v) {
  /* (u x r) * (1 / d) is simplified to (u x r) / d in the SX graph: the division here too */
  double norm = sqrt(rr + core2);
  double d = FK_FOUR_PI * (norm * (norm - ((u[0] * r0 + u[1] * r1) + u[2] * r2)) + core2);
  v[0] = (u[1] * r2 - u[2] * r1) / d;
  v[1] = (u[2] * r0 - u[0] * r2) / d;
  v[2] = (u[0] * r1 - u[1] * r0) / d;
}
#endif

void fk_influence(const double* restrict p, double* restrict w_t, double* restrict w_n) {
#if FK_PAIR_N > 0
  enum { N = FK_PAIR_N };
  const double *X = p, *T = p + 3 * N, *Nn = p + 6 * N, *A = p + 9 * N, *B = p + 12 * N;
  const double *length2 = p + 15 * N, *core2 = p + 16 * N, *leg_core2 = p + 17 * N, *u = p + 17 * N + N * N;
  for (int i = 0; i < N; ++i) {
    const double x0 = X[i], x1 = X[N + i], x2 = X[2 * N + i];
    const double t0 = T[i], t1 = T[N + i], t2 = T[2 * N + i], n0 = Nn[i], n1 = Nn[N + i], n2 = Nn[2 * N + i];
    for (int j = 0; j < N; ++j) {  /* one row: contiguous in j, so that it vectorises */
      double a0 = x0 - A[j], a1 = x1 - A[N + j], a2 = x2 - A[2 * N + j];
      double b0 = x0 - B[j], b1 = x1 - B[N + j], b2 = x2 - B[2 * N + j];
      double aa = (a0 * a0 + a1 * a1) + a2 * a2, bb = (b0 * b0 + b1 * b1) + b2 * b2;
      double r1 = sqrt(aa + core2[j]), r2 = sqrt(bb + core2[j]);
      double rr = r1 * r2;
      double scale = (r1 + r2) / (FK_FOUR_PI * (rr * (rr + ((a0 * b0 + a1 * b1) + a2 * b2)) + core2[j] * length2[j]));
      double la[3], lb[3], c = leg_core2[i * N + j];
      fk_leg(u, b0, b1, b2, bb, c, lb);
      fk_leg(u, a0, a1, a2, aa, c, la);
      double v0 = (((a1 * b2 - a2 * b1) * scale) + lb[0]) - la[0];
      double v1 = (((a2 * b0 - a0 * b2) * scale) + lb[1]) - la[1];
      double v2 = (((a0 * b1 - a1 * b0) * scale) + lb[2]) - la[2];
      w_t[i * N + j] = (t0 * v0 + t1 * v1) + t2 * v2;
      w_n[i * N + j] = (n0 * v0 + n1 * v1) + n2 * v2;
    }
  }
#else
  (void)p; (void)w_t; (void)w_n;
#endif
}
