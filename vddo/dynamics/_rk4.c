/* RK4 stage arithmetic for vector-space models (the plant's hot path in vddo.sim.rk4_step).
 *
 * The four accelerations come from Pinocchio (pin.aba, called from Python); this module only
 * forms the stage states and the final combination, the ~20 NumPy operations on 2n-vectors
 * that otherwise cost more than the four aba calls. Same operations in the same order as the
 * NumPy path of rk4_step, so the two agree bit for bit (tested; built with -ffp-contract=off).
 *
 * Workspace ws (float64, C-contiguous, 14n): q0, v0, qs, vs (the current stage's state, which
 * Python passes to the torque and aba), V (4n: stage velocities), A (4n: stage accelerations).
 *   bind(ws, n) -> capsule
 *   begin(capsule, q, v)          q0 = qs = q, v0 = vs = v
 *   stage(capsule, i, a, h)       stores (vs, a) as stage i; i < 3: the next stage's state
 *                                 qs = q0 + c·vs, vs = v0 + c·a (c = h/2, h/2, h); i = 3: the
 *                                 step's end, qs = q0 + (h/6)(V1 + 2(V2 + V3) + V4), vs alike.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#define CAPSULE "vddo._rk4.Bound"

typedef struct {
    Py_buffer ws;
    int n;
} Bound;

static void bound_free(PyObject *cap) {
    Bound *B = (Bound *)PyCapsule_GetPointer(cap, CAPSULE);
    if (B) {
        PyBuffer_Release(&B->ws);
        PyMem_Free(B);
    }
}

static PyObject *rk4_bind(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "_rk4.bind(ws, n)");
        return NULL;
    }
    long n = PyLong_AsLong(args[1]);
    if (n == -1 && PyErr_Occurred()) return NULL;
    Bound *B = (Bound *)PyMem_Calloc(1, sizeof(Bound));
    if (!B) return PyErr_NoMemory();
    if (PyObject_GetBuffer(args[0], &B->ws, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) <
        0) {
        PyMem_Free(B);
        return NULL;
    }
    if (n < 1 || B->ws.itemsize != 8 || B->ws.format[0] != 'd' || B->ws.len < 8 * 14 * n) {
        PyErr_Format(PyExc_ValueError, "_rk4.bind: ws must be float64 with at least 14n = %ld "
                                       "entries", 14 * n);
        PyBuffer_Release(&B->ws);
        PyMem_Free(B);
        return NULL;
    }
    B->n = (int)n;
    PyObject *cap = PyCapsule_New(B, CAPSULE, bound_free);
    if (!cap) {
        PyBuffer_Release(&B->ws);
        PyMem_Free(B);
    }
    return cap;
}

/* a float64 vector of length n, any stride: copied into dst */
static int read_vector(PyObject *o, int n, double *dst, const char *what) {
    Py_buffer b;
    if (PyObject_GetBuffer(o, &b, PyBUF_STRIDES | PyBUF_FORMAT) < 0) return -1;
    if (b.ndim != 1 || b.shape[0] != n || b.itemsize != 8 || b.format[0] != 'd') {
        PyErr_Format(PyExc_ValueError, "_rk4: %s must be a float64 vector of length %d", what, n);
        PyBuffer_Release(&b);
        return -1;
    }
    for (int i = 0; i < n; i++) dst[i] = *(const double *)((const char *)b.buf + i * b.strides[0]);
    PyBuffer_Release(&b);
    return 0;
}

static Bound *get_bound(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t want) {
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError, "_rk4: expected %zd arguments", want);
        return NULL;
    }
    return (Bound *)PyCapsule_GetPointer(args[0], CAPSULE);
}

static PyObject *rk4_begin(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    Bound *B = get_bound(args, nargs, 3);
    if (!B) return NULL;
    const int n = B->n;
    double *w = (double *)B->ws.buf, *q0 = w, *v0 = w + n, *qs = w + 2 * n, *vs = w + 3 * n;
    if (read_vector(args[1], n, q0, "q") < 0 || read_vector(args[2], n, v0, "v") < 0)
        return NULL;
    for (int i = 0; i < n; i++) qs[i] = q0[i], vs[i] = v0[i];
    Py_RETURN_NONE;
}

static PyObject *rk4_stage(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    Bound *B = get_bound(args, nargs, 4);
    if (!B) return NULL;
    const int n = B->n;
    const long i = PyLong_AsLong(args[1]);
    const double h = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) return NULL;
    if (i < 0 || i > 3) {
        PyErr_SetString(PyExc_ValueError, "_rk4.stage: i must be 0, 1, 2 or 3");
        return NULL;
    }
    double *w = (double *)B->ws.buf, *q0 = w, *v0 = w + n, *qs = w + 2 * n, *vs = w + 3 * n;
    double *V = w + 4 * n, *A = w + 8 * n;
    if (read_vector(args[2], n, A + i * n, "a") < 0) return NULL;
    for (int j = 0; j < n; j++) V[i * n + j] = vs[j];
    if (i < 3) {
        const double c = i == 2 ? h : 0.5 * h;
        for (int j = 0; j < n; j++) {
            qs[j] = q0[j] + c * vs[j];
            vs[j] = v0[j] + c * A[i * n + j];
        }
    } else {
        const double c = h / 6.0;
        for (int j = 0; j < n; j++) {
            qs[j] = q0[j] + c * ((V[j] + 2.0 * (V[n + j] + V[2 * n + j])) + V[3 * n + j]);
            vs[j] = v0[j] + c * ((A[j] + 2.0 * (A[n + j] + A[2 * n + j])) + A[3 * n + j]);
        }
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"bind", (PyCFunction)(void (*)(void))rk4_bind, METH_FASTCALL, "bind(ws, n) -> capsule"},
    {"begin", (PyCFunction)(void (*)(void))rk4_begin, METH_FASTCALL, "begin(capsule, q, v)"},
    {"stage", (PyCFunction)(void (*)(void))rk4_stage, METH_FASTCALL,
     "stage(capsule, i, a, h); see the C source's header"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_rk4", "RK4 stage arithmetic (vddo.dynamics.rk4_step).", -1, methods,
    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__rk4(void) { return PyModule_Create(&module); }
