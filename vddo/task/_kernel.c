/* Compiled task-state snapshot (the hot path of TaskState.update).
 *
 * Same quantities and formulas as the NumPy reference in state.py (module docstring there):
 * built-in constraint rows from the frame data Pinocchio already computed, the generalised
 * cross product Z, Ż, M⁻¹ (Cholesky), Λ_x, J^{+M}, Λ_n, N, ẋ, ν, Γ_x, Γ_xn, Γ_n. It exists
 * because the NumPy version spends ~90 % of its time in per-call overhead on ≤ 7×7 arrays.
 *
 * Python functions (METH_FASTCALL):
 *   bind(ws, spec_i, spec_f, q, v, M, C) -> capsule   (checks the spec against the arrays once;
 *     their buffers are held, so the arrays must keep their storage: RobotState's contract)
 *   update(capsule, H_0, J_0, Jd_0, H_1, J_1, Jd_1, ...)
 *     ws      float64[*] writable, C-contiguous: outputs at the offsets in spec_i's header
 *     spec_i  int64[*]: n, m, n_terms, n_frames, 12 output offsets, then 8 ints per term
 *     spec_f  float64[*]: cond_max², then 4 floats per term
 *     q, v    float64 vectors; M, C float64 n×n (any strides)
 *     H_k     4×4 homogeneous placement of frame k; J_k, Jd_k 6×n LOCAL_WORLD_ALIGNED
 *   returns (status, Lambda_n, nu, Gamma_n); status 0 ok, 1 the cheap condition bound on J
 *   exceeded cond_max (everything computed; the caller decides with an SVD), 2 det(JJᵀ) ≤ 0
 *   or J M⁻¹ Jᵀ not positive definite (nothing after Z computed), 3 M not positive definite,
 *   4 a planar angle is undefined (frame axis ∥ rotation axis; nothing computed).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define NMAX 40
#define RHO_MIN 1e-12 /* terms.RHO_MIN: 1 − (a·d)² below which a planar angle is undefined */
#define MAXFRAMES 16
#define HDR 16 /* n, m, n_terms, n_frames, 12 offsets */
#define TI 8   /* ints per term */
#define TF 4   /* floats per term */

enum { K_USER = 0, K_JOINT = 1, K_POSITION = 2, K_ANGLE = 3 };
enum { O_X, O_XD, O_J, O_JD, O_Z, O_ZD, O_MINV, O_LX, O_JPM, O_N, O_GX, O_GXN };

typedef struct {
    char *buf;
    Py_ssize_t s0, s1;
} View; /* strided 2-D read access */

#define AT(V, i, j) (*(const double *)((V).buf + (i) * (V).s0 + (j) * (V).s1))

static int get_view(PyObject *o, Py_buffer *b, View *v, Py_ssize_t r, Py_ssize_t c,
                    const char *what) {
    if (PyObject_GetBuffer(o, b, PyBUF_STRIDES | PyBUF_FORMAT) < 0) return -1;
    int ok = b->itemsize == 8 && b->format && b->format[0] == 'd' && b->format[1] == 0;
    if (ok && b->ndim == 2) {
        ok = b->shape[0] >= r && b->shape[1] >= c;
        v->s0 = b->strides[0];
        v->s1 = b->strides[1];
    } else if (ok && b->ndim == 1) {
        ok = r == 1 && b->shape[0] >= c;
        v->s0 = 0;
        v->s1 = b->strides[0];
    } else {
        ok = 0;
    }
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "_kernel.update: %s must be float64 of shape (%zd, %zd)",
                     what, r, c);
        PyBuffer_Release(b);
        return -1;
    }
    v->buf = (char *)b->buf;
    return 0;
}

/* Z ∝ null(J) for J ∈ R^{m×n}, m = n − 1, as the generalised cross product z (z_i =
 * (−1)^i det(J without column i)) from one LU of Jᵀ instead of n determinants: with row
 * pivoting P Jᵀ = L U, the coordinate k left unpivoted gives the null vector y of J with
 * y_k = 1 (L's last row and back substitution), and z = z_k y with
 * z_k = (−1)^k det(J without column k) = sign(P) (−1)^{n−1} Π U_ii.
 * Writes Z = z/|z| and returns |z|² = det(J Jᵀ), or 0 if a pivot vanished (rank loss). */
static double null_vector(const double *J, int m, int n, double *Z) {
    double T[NMAX * NMAX], w[NMAX], prod = 1.0;
    int perm[NMAX], sgn = 1;
    for (int i = 0; i < n; i++) {
        perm[i] = i;
        for (int c = 0; c < m; c++) T[i * m + c] = J[c * n + i];
    }
    for (int c = 0; c < m; c++) {
        int p = c;
        double best = fabs(T[c * m + c]);
        for (int r = c + 1; r < n; r++)
            if (fabs(T[r * m + c]) > best) best = fabs(T[r * m + c]), p = r;
        if (!(best > 0.0)) return 0.0;
        if (p != c) {
            for (int j = 0; j < m; j++) {
                double t = T[c * m + j];
                T[c * m + j] = T[p * m + j];
                T[p * m + j] = t;
            }
            int t = perm[c];
            perm[c] = perm[p];
            perm[p] = t;
            sgn = -sgn;
        }
        const double piv = T[c * m + c];
        prod *= piv;
        for (int r = c + 1; r < n; r++) {
            const double f = T[r * m + c] /= piv;
            if (f != 0.0)
                for (int j = c + 1; j < m; j++) T[r * m + j] -= f * T[c * m + j];
        }
    }
    /* L1ᵀ w = −ℓᵀ with ℓ = L's last row (the unpivoted coordinate), w_{n−1} = 1 */
    double y2 = 1.0;
    for (int i = m - 1; i >= 0; i--) {
        double s = -T[m * m + i];
        for (int r = i + 1; r < m; r++) s -= T[r * m + i] * w[r];
        w[i] = s;
        y2 += s * s;
    }
    w[m] = 1.0;
    const double zk = (n % 2 ? 1.0 : -1.0) * sgn * prod; /* sign(P) (−1)^{n−1} Π U_ii */
    const double scale = (zk > 0 ? 1.0 : -1.0) / sqrt(y2);
    for (int i = 0; i < n; i++) Z[perm[i]] = w[i] * scale;
    return zk * zk * y2;
}

/* Inverse of the symmetric positive definite k×k matrix a (row-major) into out, through
 * a = L Lᵀ and out = L⁻ᵀ L⁻¹ (exactly symmetric). Returns 0, or -1 if a is not SPD. */
static int spd_inverse(const double *a, double *out, int k) {
    double L[NMAX * NMAX], Li[NMAX * NMAX];
    for (int i = 0; i < k; i++) {
        for (int j = 0; j <= i; j++) {
            double s = a[i * k + j];
            for (int p = 0; p < j; p++) s -= L[i * k + p] * L[j * k + p];
            if (i == j) {
                if (!(s > 0.0)) return -1;
                L[i * k + i] = sqrt(s);
            } else {
                L[i * k + j] = s / L[j * k + j];
            }
        }
    }
    for (int j = 0; j < k; j++) { /* column j of L⁻¹ by forward substitution */
        for (int i = 0; i < j; i++) Li[i * k + j] = 0.0;
        Li[j * k + j] = 1.0 / L[j * k + j];
        for (int i = j + 1; i < k; i++) {
            double s = 0.0;
            for (int p = j; p < i; p++) s -= L[i * k + p] * Li[p * k + j];
            Li[i * k + j] = s / L[i * k + i];
        }
    }
    for (int i = 0; i < k; i++)
        for (int j = i; j < k; j++) {
            double s = 0.0;
            for (int p = j; p < k; p++) s += Li[p * k + i] * Li[p * k + j];
            out[i * k + j] = out[j * k + i] = s;
        }
    return 0;
}

static PyObject *result(int status, double ln, double nu, double gn) {
    return Py_BuildValue("(iddd)", status, ln, nu, gn);
}

#define CAPSULE "vddo.task._kernel.Bound"

/* The arrays that keep their storage from tick to tick (workspace, spec, q, v, M, C), bound
 * once: their buffers are held for the capsule's life, so a tick acquires only frame data. */
typedef struct {
    Py_buffer b[7];
    int nb, n, m, nt, nfr;
    View vq, vv, vM, vC;
} Bound;

static void bound_release(Bound *B) {
    while (B->nb > 0) PyBuffer_Release(&B->b[--B->nb]);
    PyMem_Free(B);
}

static void bound_free(PyObject *cap) {
    Bound *B = (Bound *)PyCapsule_GetPointer(cap, CAPSULE);
    if (B) bound_release(B);
}

static PyObject *bad_spec(Bound *B, const char *what) {
    PyErr_Format(PyExc_ValueError, "_kernel.bind: inconsistent spec (%s)", what);
    bound_release(B);
    return NULL;
}

static PyObject *kernel_bind(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "_kernel.bind(ws, spec_i, spec_f, q, v, M, C)");
        return NULL;
    }
    Bound *B = (Bound *)PyMem_Calloc(1, sizeof(Bound));
    if (!B) return PyErr_NoMemory();
    if (PyObject_GetBuffer(args[0], &B->b[0], PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS) < 0 ||
        (B->nb = 1, PyObject_GetBuffer(args[1], &B->b[1], PyBUF_C_CONTIGUOUS) < 0) ||
        (B->nb = 2, PyObject_GetBuffer(args[2], &B->b[2], PyBUF_C_CONTIGUOUS) < 0)) {
        bound_release(B);
        return NULL;
    }
    B->nb = 3;
    const long long *si = (const long long *)B->b[1].buf;
    const Py_ssize_t nsi = B->b[1].len / 8, nsf = B->b[2].len / 8, nws = B->b[0].len / 8;
    if (B->b[1].itemsize != 8 || B->b[2].itemsize != 8 || nsi < HDR)
        return bad_spec(B, "spec_i int64, spec_f float64");
    const int n = (int)si[0], m = (int)si[1], nt = (int)si[2], nfr = (int)si[3];
    B->n = n, B->m = m, B->nt = nt, B->nfr = nfr;
    if (n < 2 || n > NMAX || m != n - 1 || nt < 0 || nfr < 0 || nfr > MAXFRAMES)
        return bad_spec(B, "n, m, frames");
    if (nsi < HDR + TI * nt || nsf < 1 + TF * nt) return bad_spec(B, "length");
    const long long size[12] = {m, m, m * n, m * n, n, n, n * n, m * m, n * m, n, m * m, m};
    for (int k = 0; k < 12; k++)
        if (si[4 + k] < 0 || si[4 + k] + size[k] > nws) return bad_spec(B, "workspace size");
    if (get_view(args[3], &B->b[3], &B->vq, 1, 1, "q") < 0) return bound_release(B), NULL;
    B->nb = 4;
    if (get_view(args[4], &B->b[4], &B->vv, 1, n, "v") < 0) return bound_release(B), NULL;
    B->nb = 5;
    if (get_view(args[5], &B->b[5], &B->vM, n, n, "M") < 0) return bound_release(B), NULL;
    B->nb = 6;
    if (get_view(args[6], &B->b[6], &B->vC, n, n, "C") < 0) return bound_release(B), NULL;
    B->nb = 7;
    const Py_ssize_t nq = B->b[3].shape[0];
    for (int t = 0; t < nt; t++) {
        const long long *ti = si + HDR + TI * t;
        if (ti[0] < K_USER || ti[0] > K_ANGLE || ti[1] < 0 || ti[1] >= m)
            return bad_spec(B, "term kind or row");
        if (ti[0] == K_JOINT && (ti[2] < 0 || ti[2] + (ti[4] ? 1 : 0) >= nq || ti[3] < 0 ||
                                 ti[3] >= n))
            return bad_spec(B, "joint index");
        if (ti[0] >= K_POSITION && (ti[2] < 0 || ti[2] >= nfr)) return bad_spec(B, "frame");
        for (int k = 3; k < (ti[0] == K_ANGLE ? 7 : ti[0] == K_POSITION ? 4 : 3); k++)
            if (ti[k] < 0 || ti[k] > 2) return bad_spec(B, "axis index");
    }
    PyObject *cap = PyCapsule_New(B, CAPSULE, bound_free);
    if (!cap) bound_release(B);
    return cap;
}

static PyObject *kernel_update(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    Bound *B = nargs > 0 ? (Bound *)PyCapsule_GetPointer(args[0], CAPSULE) : NULL;
    if (!B) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "_kernel.update(bound, ...)");
        return NULL;
    }
    const int n = B->n, m = B->m, nt = B->nt, nfr = B->nfr;
    if (nargs != 1 + 3 * nfr) {
        PyErr_Format(PyExc_TypeError, "_kernel.update: needs %d frame arrays", 3 * nfr);
        return NULL;
    }
    const long long *si = (const long long *)B->b[1].buf, *off = si + 4;
    const double *sf = (const double *)B->b[2].buf;
    double *ws = (double *)B->b[0].buf;
    const View vq = B->vq, vv = B->vv, vM = B->vM, vC = B->vC;
    Py_buffer bf[3 * MAXFRAMES];
    View fr[3 * MAXFRAMES];
    int nbf = 0;
    PyObject *ret = NULL;
    for (; nbf < 3 * nfr; nbf++) {
        int rows = nbf % 3 == 0 ? 4 : 6, cols = nbf % 3 == 0 ? 4 : n;
        if (get_view(args[1 + nbf], &bf[nbf], &fr[nbf], rows, cols, "frame data") < 0)
            goto rel_frames;
    }

    double *x = ws + off[O_X], *xd = ws + off[O_XD], *J = ws + off[O_J], *Jd = ws + off[O_JD];
    double *Z = ws + off[O_Z], *Zd = ws + off[O_ZD], *Minv = ws + off[O_MINV];
    double *Lx = ws + off[O_LX], *Jp = ws + off[O_JPM], *N = ws + off[O_N];
    double *Gx = ws + off[O_GX], *Gxn = ws + off[O_GXN];
    double v[NMAX], M[NMAX * NMAX], C[NMAX * NMAX];
    for (int i = 0; i < n; i++) v[i] = AT(vv, 0, i);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) M[i * n + j] = AT(vM, i, j), C[i * n + j] = AT(vC, i, j);

    /* ---- constraint rows ---- */
    for (int t = 0; t < nt; t++) {
        const long long *ti = si + HDR + TI * t;
        const double *tf = sf + 1 + TF * t;
        const int kind = (int)ti[0], row = (int)ti[1];
        double *Jr = J + row * n, *Jdr = Jd + row * n;
        if (kind == K_JOINT) { /* ti: iq, iv, continuous; tf: target, cos, sin */
            const int iq = (int)ti[2], iv = (int)ti[3];
            if (ti[4]) {
                double c = AT(vq, 0, iq), s = AT(vq, 0, iq + 1);
                x[row] = atan2(s * tf[1] - c * tf[2], c * tf[1] + s * tf[2]);
            } else {
                x[row] = AT(vq, 0, iq) - tf[0];
            }
            memset(Jr, 0, sizeof(double) * n);
            memset(Jdr, 0, sizeof(double) * n);
            Jr[iv] = 1.0;
        } else if (kind == K_POSITION) { /* ti: frame, axis; tf: target */
            const View H = fr[3 * ti[2]], Jf = fr[3 * ti[2] + 1], Jdf = fr[3 * ti[2] + 2];
            const int k = (int)ti[3];
            x[row] = AT(H, k, 3) - tf[0];
            for (int c = 0; c < n; c++) Jr[c] = AT(Jf, k, c), Jdr[c] = AT(Jdf, k, c);
        } else if (kind == K_ANGLE) { /* ti: frame, ia, ir, j, ib; tf: target, s_r, s_sin, s_b */
            const View H = fr[3 * ti[2]], Jf = fr[3 * ti[2] + 1], Jdf = fr[3 * ti[2] + 2];
            const int ia = (int)ti[3], ir = (int)ti[4], jj = (int)ti[5], ib = (int)ti[6];
            double d[3], o[3] = {0, 0, 0}, dd[3], w[3], wd[3];
            for (int i = 0; i < 3; i++) d[i] = tf[3] * AT(H, i, ib);
            for (int i = 0; i < 3; i++)
                for (int c = 0; c < n; c++) o[i] += AT(Jf, 3 + i, c) * v[c];
            dd[0] = o[1] * d[2] - o[2] * d[1];
            dd[1] = o[2] * d[0] - o[0] * d[2];
            dd[2] = o[0] * d[1] - o[1] * d[0];
            const double al = d[ia], rho = 1.0 - al * al, ald = dd[ia];
            if (rho <= RHO_MIN) { /* d ∥ a: the angle is undefined (NaN goes on) */
                ret = result(4, NAN, NAN, NAN);
                goto rel_frames;
            }
            const double kk = 2.0 * al * ald / rho;
            for (int i = 0; i < 3; i++) w[i] = -al * d[i] / rho;
            w[ia] += 1.0 / rho;
            for (int i = 0; i < 3; i++) wd[i] = (-ald * d[i] - al * dd[i]) / rho + w[i] * kk;
            const double phi = atan2(tf[2] * d[jj], tf[1] * d[ir]) - tf[0];
            double r = fmod(phi + M_PI, 2.0 * M_PI); /* Python's %: result in [0, 2π) */
            if (r < 0) r += 2.0 * M_PI;
            x[row] = r - M_PI;
            for (int c = 0; c < n; c++) {
                const double a0 = AT(Jf, 3, c), a1 = AT(Jf, 4, c), a2 = AT(Jf, 5, c);
                Jr[c] = w[0] * a0 + w[1] * a1 + w[2] * a2;
                Jdr[c] = wd[0] * a0 + wd[1] * a1 + wd[2] * a2 + w[0] * AT(Jdf, 3, c) +
                         w[1] * AT(Jdf, 4, c) + w[2] * AT(Jdf, 5, c);
            }
        } /* K_USER rows were written by the caller */
    }

    /* ---- Z (generalised cross product, unit norm), cheap condition bound ---- */
    double fro2 = 0.0;
    for (int i = 0; i < m * n; i++) fro2 += J[i] * J[i];
    const double z2 = null_vector(J, m, n, Z);
    if (!(z2 > 0.0)) {
        ret = result(2, NAN, NAN, NAN);
        goto rel_frames;
    }
    /* cond(J)² ≤ |J|_F^{2m} / det(JJᵀ): status 1 asks the caller for the exact SVD */
    const int status = pow(fro2, m) / z2 > sf[0] ? 1 : 0;

    /* ---- M⁻¹, Λ_x = (J M⁻¹ Jᵀ)⁻¹, J^{+M} = M⁻¹ Jᵀ Λ_x ---- */
    if (spd_inverse(M, Minv, n) < 0) {
        ret = result(3, NAN, NAN, NAN);
        goto rel_frames;
    }
    double JMi[NMAX * NMAX], A0[NMAX * NMAX];
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int p = 0; p < n; p++) s += J[i * n + p] * Minv[p * n + j];
            JMi[i * n + j] = s;
        }
    for (int i = 0; i < m; i++)
        for (int j = i; j < m; j++) {
            double s = 0.0;
            for (int p = 0; p < n; p++) s += JMi[i * n + p] * J[j * n + p];
            A0[i * m + j] = A0[j * m + i] = s;
        }
    if (spd_inverse(A0, Lx, m) < 0) {
        ret = result(2, NAN, NAN, NAN);
        goto rel_frames;
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < m; j++) {
            double s = 0.0;
            for (int p = 0; p < m; p++) s += JMi[p * n + i] * Lx[p * m + j];
            Jp[i * m + j] = s;
        }

    /* ---- Ż = Z (Z·y) − y with y = J^{+M} J̇ Zᵀ ---- */
    double t[NMAX], y[NMAX], zy = 0.0;
    for (int i = 0; i < m; i++) {
        double s = 0.0;
        for (int c = 0; c < n; c++) s += Jd[i * n + c] * Z[c];
        t[i] = s;
    }
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int p = 0; p < m; p++) s += Jp[i * m + p] * t[p];
        y[i] = s;
        zy += Z[i] * s;
    }
    for (int i = 0; i < n; i++) Zd[i] = Z[i] * zy - y[i];

    /* ---- Λ_n = Z M Zᵀ, N = Z M / Λ_n, ẋ = J v, ν = N v ---- */
    double ln = 0.0, nu = 0.0;
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int c = 0; c < n; c++) s += M[i * n + c] * Z[c];
        N[i] = s;
        ln += Z[i] * s;
    }
    for (int i = 0; i < n; i++) N[i] /= ln, nu += N[i] * v[i];
    for (int i = 0; i < m; i++) {
        double s = 0.0;
        for (int c = 0; c < n; c++) s += J[i * n + c] * v[c];
        xd[i] = s;
    }

    /* ---- A = J M⁻¹ C − J̇; Γ_x = Λ_x A J^{+M}, Γ_xn = Λ_x A Zᵀ, Γ_n = Z(C Zᵀ + M Żᵀ) ---- */
    double A[NMAX * NMAX], AJ[NMAX * NMAX], AZ[NMAX];
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            double s = -Jd[i * n + j];
            for (int p = 0; p < n; p++) s += JMi[i * n + p] * C[p * n + j];
            A[i * n + j] = s;
        }
    for (int i = 0; i < m; i++) {
        double s = 0.0;
        for (int c = 0; c < n; c++) s += A[i * n + c] * Z[c];
        AZ[i] = s;
        for (int j = 0; j < m; j++) {
            double u = 0.0;
            for (int c = 0; c < n; c++) u += A[i * n + c] * Jp[c * m + j];
            AJ[i * m + j] = u;
        }
    }
    for (int i = 0; i < m; i++) {
        double s = 0.0;
        for (int p = 0; p < m; p++) s += Lx[i * m + p] * AZ[p];
        Gxn[i] = s;
        for (int j = 0; j < m; j++) {
            double u = 0.0;
            for (int p = 0; p < m; p++) u += Lx[i * m + p] * AJ[p * m + j];
            Gx[i * m + j] = u;
        }
    }
    double gn = 0.0;
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int c = 0; c < n; c++) s += C[i * n + c] * Z[c] + M[i * n + c] * Zd[c];
        gn += Z[i] * s;
    }
    ret = result(status, ln, nu, gn);

rel_frames:
    while (nbf > 0) PyBuffer_Release(&bf[--nbf]);
    return ret;
}

static PyMethodDef methods[] = {
    {"bind", (PyCFunction)(void (*)(void))kernel_bind, METH_FASTCALL,
     "bind(ws, spec_i, spec_f, q, v, M, C) -> capsule; see the C source's header."},
    {"update", (PyCFunction)(void (*)(void))kernel_update, METH_FASTCALL,
     "update(bound, H_0, J_0, Jd_0, ...) -> (status, Lambda_n, nu, Gamma_n)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernel",
                                    "Compiled task-state snapshot (vddo.task.state).", -1,
                                    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__kernel(void) {
    PyObject *mod = PyModule_Create(&module);
    if (mod && PyModule_AddIntConstant(mod, "NMAX", NMAX) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    if (mod && PyModule_AddIntConstant(mod, "MAXFRAMES", MAXFRAMES) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
