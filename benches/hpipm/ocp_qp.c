/*
 * HPIPM on a QP that recede's bench wrote (`riccati_qp --write-qp FILE`,
 * the text form of `recede_benches::riccati_qp::write_text`): cold and
 * warm solves timed, for the comparison `cargo xtask bench` runs against
 * the HPIPM that CasADi's wheel ships.
 *
 *   ocp_qp FILE SOLVES BATCHES MODE TOL
 *
 * MODE is HPIPM's `hpipm_mode` (0 SPEED_ABS, 1 SPEED, 2 BALANCE,
 * 3 ROBUST), its defaults kept but for the iteration limit (50, recede's)
 * and the four tolerances (TOL). A cold solve starts from HPIPM's own
 * point (`warm_start` 0), a warm one from the last solution, primal and
 * dual (`warm_start` 2). Prints one tab-separated line per start: the
 * mode, N, cold|warm, HPIPM's status, iterations, the fastest batch's
 * microseconds per solve, and the largest |v - v_recede| against the
 * solution in FILE (the check that both solved the same QP).
 *
 * The QP's box bounds and general rows must be two-sided and finite and
 * its rows hard: HPIPM's form has no infinite bound, and the harness no
 * soft rows; anything else is refused with a message, exit status 2.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hpipm_d_ocp_qp.h"
#include "hpipm_d_ocp_qp_dim.h"
#include "hpipm_d_ocp_qp_ipm.h"
#include "hpipm_d_ocp_qp_sol.h"

static void fail(const char *what) {
  fprintf(stderr, "ocp_qp: %s\n", what);
  exit(2);
}

static double *read_values(FILE *f, int count) {
  double *v = calloc(count > 0 ? count : 1, sizeof(double));
  if (!v) fail("out of memory");
  char word[64];
  for (int i = 0; i < count; i++) {
    if (fscanf(f, "%63s", word) != 1) fail("the QP file ends early");
    char *end;
    v[i] = strtod(word, &end);
    if (*end != '\0') fail("a value of the QP file is not a number");
  }
  return v;
}

static double seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
  if (argc != 6) fail("usage: ocp_qp FILE SOLVES BATCHES MODE TOL");
  int solves = atoi(argv[2]), batches = atoi(argv[3]), mode = atoi(argv[4]);
  double tol = atof(argv[5]);
  if (solves < 1 || batches < 1 || mode < 0 || mode > 3 || !(tol > 0))
    fail("SOLVES and BATCHES must be positive, MODE 0 to 3, TOL positive");
  FILE *f = fopen(argv[1], "r");
  if (!f) fail("cannot open the QP file");
  char word[64];
  int version, n;
  if (fscanf(f, "%63s %d", word, &version) != 2 || strcmp(word, "recede-ocp-qp") != 0 ||
      version != 1)
    fail("not a recede-ocp-qp 1 file");
  if (fscanf(f, "%d", &n) != 1 || n < 1) fail("no horizon");
  int *nx = calloc(n + 1, sizeof(int)), *nu = calloc(n + 1, sizeof(int));
  int *ng = calloc(n + 1, sizeof(int)), *nbx = calloc(n + 1, sizeof(int));
  int *nbu = calloc(n + 1, sizeof(int)), *ns = calloc(n + 1, sizeof(int));
  for (int k = 0; k <= n; k++)
    if (fscanf(f, "%d %d %d", &nx[k], &nu[k], &ng[k]) != 3 || nx[k] < 0 || nu[k] < 0 ||
        ng[k] < 0)
      fail("bad stage sizes");
  /* HPIPM's data per stage: row-major as recede's (d_ocp_qp_set_all_rowmaj). */
  double **A = calloc(n + 1, sizeof(double *)), **B = calloc(n + 1, sizeof(double *));
  double **b = calloc(n + 1, sizeof(double *)), **Q = calloc(n + 1, sizeof(double *));
  double **S = calloc(n + 1, sizeof(double *)), **R = calloc(n + 1, sizeof(double *));
  double **q = calloc(n + 1, sizeof(double *)), **r = calloc(n + 1, sizeof(double *));
  double **C = calloc(n + 1, sizeof(double *)), **D = calloc(n + 1, sizeof(double *));
  double **lg = calloc(n + 1, sizeof(double *)), **ug = calloc(n + 1, sizeof(double *));
  double **lbx = calloc(n + 1, sizeof(double *)), **ubx = calloc(n + 1, sizeof(double *));
  double **lbu = calloc(n + 1, sizeof(double *)), **ubu = calloc(n + 1, sizeof(double *));
  int **idxbx = calloc(n + 1, sizeof(int *)), **idxbu = calloc(n + 1, sizeof(int *));
  for (int k = 0; k <= n; k++) {
    int x = nx[k], u = nu[k], v = x + u, g = ng[k], x1 = k < n ? nx[k + 1] : 0;
    A[k] = read_values(f, x1 * x);
    B[k] = read_values(f, x1 * u);
    b[k] = read_values(f, x1);
    double *h = read_values(f, v * v), *grad = read_values(f, v);
    double *d = read_values(f, g * v), *lo = read_values(f, g), *up = read_values(f, g);
    double *lb = read_values(f, v), *ub = read_values(f, v), *rho = read_values(f, g);
    R[k] = calloc(u * u + 1, sizeof(double));
    S[k] = calloc(u * x + 1, sizeof(double));
    Q[k] = calloc(x * x + 1, sizeof(double));
    r[k] = grad;
    q[k] = grad + u;
    for (int i = 0; i < u; i++)
      for (int j = 0; j < v; j++) {
        if (j < u)
          R[k][i * u + j] = h[i * v + j];
        else
          S[k][i * x + j - u] = h[i * v + j];
      }
    for (int i = 0; i < x; i++)
      for (int j = 0; j < x; j++) Q[k][i * x + j] = h[(u + i) * v + u + j];
    D[k] = calloc(g * u + 1, sizeof(double));
    C[k] = calloc(g * x + 1, sizeof(double));
    for (int i = 0; i < g; i++) {
      for (int j = 0; j < u; j++) D[k][i * u + j] = d[i * v + j];
      for (int j = 0; j < x; j++) C[k][i * x + j] = d[i * v + u + j];
      if (!isfinite(lo[i]) || !isfinite(up[i])) fail("a general row is one-sided");
      if (!isinf(rho[i])) fail("a soft row (the harness takes hard rows only)");
    }
    lg[k] = lo;
    ug[k] = up;
    idxbu[k] = calloc(u + 1, sizeof(int));
    idxbx[k] = calloc(x + 1, sizeof(int));
    lbu[k] = calloc(u + 1, sizeof(double));
    ubu[k] = calloc(u + 1, sizeof(double));
    lbx[k] = calloc(x + 1, sizeof(double));
    ubx[k] = calloc(x + 1, sizeof(double));
    for (int i = 0; i < v; i++) {
      if (isinf(lb[i]) && isinf(ub[i])) continue;
      if (isinf(lb[i]) || isinf(ub[i])) fail("a box bound is one-sided");
      if (i < u) {
        idxbu[k][nbu[k]] = i;
        lbu[k][nbu[k]] = lb[i];
        ubu[k][nbu[k]++] = ub[i];
      } else {
        idxbx[k][nbx[k]] = i - u;
        lbx[k][nbx[k]] = lb[i];
        ubx[k][nbx[k]++] = ub[i];
      }
    }
  }
  if (fscanf(f, "%63s", word) != 1 || strcmp(word, "solution") != 0)
    fail("the QP file has no solution to compare with");
  double **reference = calloc(n + 1, sizeof(double *));
  for (int k = 0; k <= n; k++) reference[k] = read_values(f, nx[k] + nu[k]);
  fclose(f);

  struct d_ocp_qp_dim dim;
  d_ocp_qp_dim_create(n, &dim, malloc(d_ocp_qp_dim_memsize(n)));
  d_ocp_qp_dim_set_all(nx, nu, nbx, nbu, ng, ns, &dim);
  struct d_ocp_qp qp;
  d_ocp_qp_create(&dim, &qp, malloc(d_ocp_qp_memsize(&dim)));
  d_ocp_qp_set_all_rowmaj(A, B, b, Q, S, R, q, r, idxbx, lbx, ubx, idxbu, lbu, ubu, C, D, lg,
                          ug, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, &qp);
  struct d_ocp_qp_sol sol;
  d_ocp_qp_sol_create(&dim, &sol, malloc(d_ocp_qp_sol_memsize(&dim)));
  struct d_ocp_qp_ipm_arg arg;
  d_ocp_qp_ipm_arg_create(&dim, &arg, malloc(d_ocp_qp_ipm_arg_memsize(&dim)));
  d_ocp_qp_ipm_arg_set_default((enum hpipm_mode)mode, &arg);
  int iter_max = 50;
  d_ocp_qp_ipm_arg_set_iter_max(&iter_max, &arg);
  d_ocp_qp_ipm_arg_set_tol_stat(&tol, &arg);
  d_ocp_qp_ipm_arg_set_tol_eq(&tol, &arg);
  d_ocp_qp_ipm_arg_set_tol_ineq(&tol, &arg);
  d_ocp_qp_ipm_arg_set_tol_comp(&tol, &arg);
  struct d_ocp_qp_ipm_ws ws;
  d_ocp_qp_ipm_ws_create(&dim, &arg, &ws, malloc(d_ocp_qp_ipm_ws_memsize(&dim, &arg)));

  static const char *names[] = {"speed_abs", "speed", "balance", "robust"};
  for (int warm = 0; warm <= 1; warm++) {
    int start = warm ? 2 : 0;
    d_ocp_qp_ipm_arg_set_warm_start(&start, &arg);
    double best = INFINITY;
    for (int batch = 0; batch < batches; batch++) {
      double t0 = seconds();
      for (int s = 0; s < solves; s++) d_ocp_qp_ipm_solve(&qp, &sol, &arg, &ws);
      double us = (seconds() - t0) * 1e6 / solves;
      if (us < best) best = us;
    }
    int status, iterations;
    d_ocp_qp_ipm_get_status(&ws, &status);
    d_ocp_qp_ipm_get_iter(&ws, &iterations);
    double diff = 0.0;
    for (int k = 0; k <= n; k++) {
      double v[nu[k] + nx[k] + 1];
      d_ocp_qp_sol_get_u(k, &sol, v);
      d_ocp_qp_sol_get_x(k, &sol, v + nu[k]);
      for (int i = 0; i < nu[k] + nx[k]; i++) diff = fmax(diff, fabs(v[i] - reference[k][i]));
    }
    printf("hpipm-%s\t%d\t%s\t%d\t%d\t%.3f\t%.3e\n", names[mode], n, warm ? "warm" : "cold",
           status, iterations, best, diff);
  }
  return 0;
}
