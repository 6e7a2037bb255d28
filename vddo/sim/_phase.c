/* The exact-step branch of vddo.sim.simulate_phase_batch for the built-in orbits, in C.
 *
 * Every trial (column) is independent: per tick its orbit terms (ξ, ∂ξ/∂θ̄, ∂ξ/∂ω̄ and for
 * the cancelled VDDO form ∂ξ/∂(ω̄²)), its law's input u and the exact held-acceleration step.
 * The arithmetic is the NumPy branch's, operation for operation and in the same order (powers
 * by orbits.power's products; a super-ellipse needs a whole n ≥ 2, else Python runs the NumPy
 * branch), so the two agree bit for bit; built with -ffp-contract=off. Python-side constants
 * (a², 2C₁, 0.5 n, 0.5 dt², ...) arrive precomputed.
 *
 *   run(ci, cf, th, om, u_prev, TH, OM, U, inc, K, dt, c2, I, I_hat)
 *     ci  int64 (B, 4): orbit kind (0 ellipse, 1 super-ellipse, 2 spiric), gain kind
 *         (0 K_ω(α_ω ω)², 1 constant), law (0 u = (w_m u₋ − a b)/(w + a²), 1 u = −b/a),
 *         cancelled form (0/1)
 *     cf  float64 (B, 16): α_θ, α_ω, θ_c, ω_c, K_ω, w, w_m, 2α_ω, then the orbit's constants
 *         (ellipse a, b, a², b², 1/b²; super-ellipse n, n−1, 0.5n, n−2; spiric C₁, C₂, C₃, 2C₁,
 *         2C₂)
 *     th, om, u_prev  float64 (B) initial state and input; TH, OM (K+1, B), U (K, B) outputs
 *     inc int64 (B): tick at which the trial became incomputable, or −1
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#define NI 4
#define NF 16

/* orbits.power for a whole exponent 0 ≤ e ≤ 64: the same products in the same order */
static double int_power(double x, int k) {
    double base = x, out = 1.0;
    int first = 1;
    while (k) {
        if (k & 1) {
            out = first ? base : out * base;
            first = 0;
        }
        k >>= 1;
        if (k) base = base * base;
    }
    return out;
}

static double npy_sign(double x) { return x > 0 ? 1.0 : x < 0 ? -1.0 : x == 0 ? 0.0 : x; }

/* a C-contiguous buffer of n 8-byte items: float64 ('d') or int64 ('l' or 'q', by platform) */
static int get(PyObject *o, Py_buffer *b, int writable, Py_ssize_t n, int integer,
               const char *what) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, b, flags) < 0) return -1;
    const char c = b->format[0];
    const int ok = integer ? (c == 'l' || c == 'q') : c == 'd';
    if (b->len != n * 8 || b->itemsize != 8 || !ok) {
        PyErr_Format(PyExc_ValueError, "_phase.run: %s must be C-contiguous %s with %zd entries",
                     what, integer ? "int64" : "float64", n);
        PyBuffer_Release(b);
        return -1;
    }
    return 0;
}

static PyObject *phase_run(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 14) {
        PyErr_SetString(PyExc_TypeError,
                        "_phase.run(ci, cf, th, om, u_prev, TH, OM, U, inc, K, dt, c2, I, I_hat)");
        return NULL;
    }
    const long K = PyLong_AsLong(args[9]);
    const double dt = PyFloat_AsDouble(args[10]), c2 = PyFloat_AsDouble(args[11]);
    const double I = PyFloat_AsDouble(args[12]), I_hat = PyFloat_AsDouble(args[13]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer b[9];
    int nb = 0;
    PyObject *ret = NULL;
    Py_buffer probe;
    if (PyObject_GetBuffer(args[2], &probe, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    const Py_ssize_t B = probe.len / 8;
    PyBuffer_Release(&probe);
    const Py_ssize_t sizes[9] = {B * NI, B * NF, B, B, B, (K + 1) * B, (K + 1) * B, K * B, B};
    const char *names[9] = {"ci", "cf", "th", "om", "u_prev", "TH", "OM", "U", "inc"};
    for (; nb < 9; nb++) /* ci and inc are int64; TH, OM, U, inc are written */
        if (get(args[nb], &b[nb], nb >= 5, sizes[nb], nb == 0 || nb == 8, names[nb]) < 0)
            goto done;
    const long long *ci = b[0].buf;
    const double *cf = b[1].buf, *th0 = b[2].buf, *om0 = b[3].buf, *up0 = b[4].buf;
    double *TH = b[5].buf, *OM = b[6].buf, *U = b[7].buf;
    long long *inc = b[8].buf;

    for (Py_ssize_t j = 0; j < B; j++) {
        const long long *pi = ci + NI * j;
        const double *pf = cf + NF * j, *o = pf + 8;
        const int orbit = (int)pi[0], gk = (int)pi[1], div = (int)pi[2], canc = (int)pi[3];
        const double at = pf[0], aw = pf[1], thc = pf[2], omc = pf[3], Kw = pf[4];
        const double w = pf[5], wm = pf[6], aw2 = pf[7];
        double th = th0[j], om = om0[j], u_prev = up0[j];
        int alive = 1;
        inc[j] = -1;
        TH[j] = th;
        OM[j] = om;
        for (long k = 0; k < K; k++) {
            double u = 0.0;
            if (alive) {
                const double tb = at * (th - thc), wb = aw * (om - omc);
                double xi, gt, gw, dsq = 0.0;
                if (orbit == 0) { /* ellipse: a, b, a², b², 1/b² */
                    const double p = tb / o[0], r = wb / o[1];
                    xi = p * p + r * r - 1.0;
                    gt = 2.0 * tb / o[2];
                    gw = 2.0 * wb / o[3];
                    dsq = o[4];
                } else if (orbit == 1) { /* super-ellipse: n, n − 1, 0.5 n, n − 2 */
                    const double at_ = fabs(tb), aw_ = fabs(wb);
                    const int n0 = (int)o[0], n1 = (int)o[1], n2 = (int)o[3];
                    xi = int_power(at_, n0) + int_power(aw_, n0) - 1.0;
                    gt = o[0] * int_power(at_, n1) * npy_sign(tb);
                    gw = o[0] * int_power(aw_, n1) * npy_sign(wb);
                    if (canc) dsq = o[2] * int_power(aw_, n2);
                } else { /* spiric: C₁, C₂, C₃, 2C₁, 2C₂ */
                    const double r2 = tb * tb + wb * wb;
                    xi = r2 * r2 - o[3] * tb * tb - o[4] * wb * wb + o[2];
                    gt = 4 * tb * (r2 - o[0]);
                    gw = 4 * wb * (r2 - o[1]);
                    if (canc) dsq = 2.0 * (tb * tb + wb * wb - o[1]);
                }
                double Kg;
                if (gk == 0) {
                    const double s = aw * om;
                    Kg = Kw * (s * s);
                } else {
                    Kg = Kw + 0.0 * om;
                }
                double a, bb;
                if (canc) {
                    a = aw2 * dsq;
                    bb = at * gt / aw + Kw * wb * xi;
                } else {
                    a = aw * gw;
                    bb = at * gt * om + Kg * xi;
                }
                u = div ? -bb / a : (wm * u_prev - a * bb) / (w + a * a);
                if (!isfinite(u)) {
                    inc[j] = k;
                    alive = 0;
                    om = 0.0; /* frozen: zero velocity and input keep θ where it is */
                    u = 0.0;
                }
            }
            const double tau = I_hat * u + 0.0;
            const double acc0 = alive ? tau / I : 0.0;
            th = th + dt * om + c2 * acc0;
            om = om + dt * acc0;
            u_prev = u;
            U[k * B + j] = u;
            TH[(k + 1) * B + j] = th;
            OM[(k + 1) * B + j] = om;
        }
    }
    ret = Py_None;
    Py_INCREF(ret);
done:
    while (nb > 0) PyBuffer_Release(&b[--nb]);
    return ret;
}

static PyMethodDef methods[] = {
    {"run", (PyCFunction)(void (*)(void))phase_run, METH_FASTCALL,
     "run(ci, cf, th, om, u_prev, TH, OM, U, inc, K, dt, c2, I, I_hat); see the C source"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_phase", "Exact-step phase batch (vddo.sim.simulate_phase_batch).",
    -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__phase(void) { return PyModule_Create(&module); }
