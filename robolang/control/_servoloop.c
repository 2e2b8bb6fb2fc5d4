/* robolang.control._servoloop: the servo loop of robolang.control.servo.ServoLoop in C.
 *
 * Optional: setup.py builds it when a C compiler and Python's headers are there; without it
 * ServoLoop runs its Python loop, which stays the reference (docs/control.md, "The servo
 * loop"). Both give the same numbers bit for bit (tests/control/test_servo_loop.py).
 *
 * Per sample k, from the state x = [q; qd] (n joints):
 *
 *     u  = clip(c_k - (Kp*q + Kd*qd), lo, hi)        recorded in tau[k]; q recorded in q_out[k]
 *     th = tanh(qd*inv_eps)                           numpy's tanh, called through Python
 *     F  = u - ((G2B*qd + cmean*th) [+ cskew*|th|])
 *     substeps times:  a = pin.aba(model, data, q, qd, F);  qd = qd + a*h;  q = q + qd*h
 *
 * one IEEE operation at a time in the Python loop's order, so every rounding is the same:
 *
 * - compiled without contraction (no fused multiply-add): setup.py passes -ffp-contract=off,
 *   and fast-math is refused below;
 * - the Python loop takes Kp*q + Kd*qd, G2B*qd and qd*inv_eps from one matrix-vector product
 *   whose other entries are exact zeros; for a finite state that is these products (the
 *   feedback's two rounded products, rounded once more when added) plus +0.0, which only
 *   turns an exact -0.0 into +0.0, as the product's zero-initialised sum does. A state with
 *   an infinity or a NaN (0*inf is NaN in that product) is not handled here: run() returns
 *   at that sample and the Python loop goes on from it;
 * - the clip is numpy's vectorised one: u if u > lo (or u is NaN) else lo, then the same
 *   against hi (which decides the sign of a zero when u and a bound are both zero);
 * - tanh is numpy's own (it rounds differently from the C library's for about a quarter of
 *   the arguments) and ABA is pin.aba itself: both are called, through Python, on numpy
 *   views of the caller's arrays, as the Python loop calls them.
 *
 * Every array is checked (dtype float64, shape, C-contiguity, writability, no overlap)
 * before it is touched; bad input raises TypeError or ValueError, never crashes.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#ifdef __FAST_MATH__
#error "the servo loop must be compiled without -ffast-math: it reorders and fuses operations"
#endif
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* Raised by Python when the calling code expects another interface (a stale build). */
#define API_VERSION 1
/* Samples between two releases of the GIL (other threads run) and checks for signals. */
#define YIELD_EVERY 1000

/* ---------------------------------------------------------------------------------------- */
/* buffer checks */

/* Get a float64 C-contiguous buffer of `obj` with ndim dims; shape[i] must equal want[i]
 * where want[i] >= 0. Returns 0, or -1 with an exception set (and nothing held). */
static int get_f64(PyObject *obj, const char *name, Py_buffer *b, int ndim,
                   const Py_ssize_t *want, int writable) {
    if (PyObject_GetBuffer(obj, b, PyBUF_RECORDS_RO) < 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s must be a float64 array (got %.100s)", name,
                     Py_TYPE(obj)->tp_name);
        return -1;
    }
    const char *fmt = b->format ? b->format : "B";
    if (!(strcmp(fmt, "d") == 0 || strcmp(fmt, "=d") == 0 ||
          (strcmp(fmt, "<d") == 0 && PY_LITTLE_ENDIAN) ||
          (strcmp(fmt, ">d") == 0 && PY_BIG_ENDIAN)) || b->itemsize != 8) {
        PyErr_Format(PyExc_TypeError, "%s must be a float64 array in native byte order "
                     "(got format '%.20s')", name, fmt);
        goto fail;
    }
    if (b->ndim != ndim) {
        PyErr_Format(PyExc_ValueError, "%s must have %d dimension%s, got %d", name, ndim,
                     ndim == 1 ? "" : "s", b->ndim);
        goto fail;
    }
    for (int i = 0; i < ndim; i++)
        if (want[i] >= 0 && b->shape[i] != want[i]) {
            PyErr_Format(PyExc_ValueError, "%s has %zd along axis %d, expected %zd", name,
                         b->shape[i], i, want[i]);
            goto fail;
        }
    if (!PyBuffer_IsContiguous(b, 'C')) {
        PyErr_Format(PyExc_ValueError, "%s must be C-contiguous", name);
        goto fail;
    }
    if (writable && b->readonly) {
        PyErr_Format(PyExc_ValueError, "%s must be writable", name);
        goto fail;
    }
    return 0;
fail:
    PyBuffer_Release(b);
    return -1;
}

static int overlap(const Py_buffer *a, const Py_buffer *b) {
    const char *a0 = a->buf, *b0 = b->buf;
    return a->len > 0 && b->len > 0 && a0 < b0 + b->len && b0 < a0 + a->len;
}

/* Copy a float64 (n,) array into dst (n doubles). */
static int copy_vec(PyObject *obj, const char *name, Py_ssize_t n, double *dst) {
    Py_buffer b;
    Py_ssize_t want[1] = {n};
    if (get_f64(obj, name, &b, 1, want, 0) < 0) return -1;
    memcpy(dst, b.buf, (size_t)n * sizeof(double));
    PyBuffer_Release(&b);
    return 0;
}

/* ---------------------------------------------------------------------------------------- */
/* the Loop type: the servo's and the plant's constants, then run() per stretch */

typedef struct {
    PyObject_HEAD
    Py_ssize_t n;
    int substeps;
    int skew;          /* asymmetric Coulomb friction: the cskew*|th| term */
    double inv_eps, h;
    double *p;         /* 8n doubles: kp kd visc cmean cskew lo hi (and one spare row) */
    PyObject *tanh, *aba, *model, *data;
    int busy;          /* run() is not re-entrant: its views of the arrays are per call */
} Loop;

static int Loop_traverse(Loop *self, visitproc visit, void *arg) {
    Py_VISIT(self->tanh);
    Py_VISIT(self->aba);
    Py_VISIT(self->model);
    Py_VISIT(self->data);
    return 0;
}

static int Loop_clear(Loop *self) {
    Py_CLEAR(self->tanh);
    Py_CLEAR(self->aba);
    Py_CLEAR(self->model);
    Py_CLEAR(self->data);
    return 0;
}

static void Loop_dealloc(Loop *self) {
    PyObject_GC_UnTrack(self);
    Loop_clear(self);
    PyMem_Free(self->p);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int Loop_init(Loop *self, PyObject *args, PyObject *kw) {
    static char *names[] = {"kp", "kd", "viscous", "coulomb_mean", "coulomb_skew", "inv_eps",
                            "lo", "hi", "h", "substeps", "tanh", "aba", "model", "data",
                            NULL};
    PyObject *kp, *kd, *visc, *cmean, *cskew, *lo, *hi, *tanh, *aba, *model, *data;
    double inv_eps, h;
    int substeps;
    if (self->busy) {
        PyErr_SetString(PyExc_RuntimeError, "Loop.__init__ while run() is running");
        return -1;
    }
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OOOOOdOOdiOOOO:Loop", names, &kp, &kd, &visc,
                                     &cmean, &cskew, &inv_eps, &lo, &hi, &h, &substeps, &tanh,
                                     &aba, &model, &data))
        return -1;
    if (substeps < 1) {
        PyErr_Format(PyExc_ValueError, "substeps must be >= 1, got %d", substeps);
        return -1;
    }
    if (!PyCallable_Check(tanh) || !PyCallable_Check(aba)) {
        PyErr_SetString(PyExc_TypeError, "tanh and aba must be callables");
        return -1;
    }
    Py_buffer b;
    Py_ssize_t any[1] = {-1};
    if (get_f64(kp, "kp", &b, 1, any, 0) < 0) return -1;
    Py_ssize_t n = b.shape[0];
    PyBuffer_Release(&b);
    if (n < 1) {
        PyErr_SetString(PyExc_ValueError, "kp must have at least one joint");
        return -1;
    }
    if ((size_t)n > PY_SSIZE_T_MAX / (8 * sizeof(double))) {
        PyErr_SetString(PyExc_ValueError, "too many joints");
        return -1;
    }
    double *p = PyMem_Calloc((size_t)(8 * n), sizeof(double));
    if (!p) {
        PyErr_NoMemory();
        return -1;
    }
    int skew = cskew != Py_None;
    if (copy_vec(kp, "kp", n, p) < 0 || copy_vec(kd, "kd", n, p + n) < 0 ||
        copy_vec(visc, "viscous", n, p + 2 * n) < 0 ||
        copy_vec(cmean, "coulomb_mean", n, p + 3 * n) < 0 ||
        (skew && copy_vec(cskew, "coulomb_skew", n, p + 4 * n) < 0) ||
        copy_vec(lo, "lo", n, p + 5 * n) < 0 || copy_vec(hi, "hi", n, p + 6 * n) < 0) {
        PyMem_Free(p);
        return -1;
    }
    PyMem_Free(self->p);   /* __init__ called again on the same object */
    self->p = p;
    self->n = n;
    self->substeps = substeps;
    self->skew = skew;
    self->inv_eps = inv_eps;
    self->h = h;
    Py_INCREF(tanh);
    Py_XSETREF(self->tanh, tanh);
    Py_INCREF(aba);
    Py_XSETREF(self->aba, aba);
    Py_INCREF(model);
    Py_XSETREF(self->model, model);
    Py_INCREF(data);
    Py_XSETREF(self->data, data);
    return 0;
}

/* numpy.ndarray, taken at import: the arrays handed to aba and tanh must be numpy's. */
static PyTypeObject *ndarray_type = NULL;

/* A numpy view x[a:b] that must alias the buffer at `at`: the object handed to aba/tanh. */
static PyObject *view_at(PyObject *x, Py_ssize_t a, Py_ssize_t b, const char *name,
                         double *at) {
    if (!PyObject_TypeCheck(x, ndarray_type)) {
        PyErr_Format(PyExc_TypeError, "%s must be a numpy array (got %.100s)", name,
                     Py_TYPE(x)->tp_name);
        return NULL;
    }
    PyObject *v = PySequence_GetSlice(x, a, b);
    if (!v) return NULL;
    Py_buffer vb;
    Py_ssize_t want[1] = {b - a};
    if (get_f64(v, name, &vb, 1, want, 1) < 0) {
        Py_DECREF(v);
        return NULL;
    }
    int ok = vb.buf == (void *)at;
    PyBuffer_Release(&vb);
    if (!ok || !PyObject_TypeCheck(v, ndarray_type)) {
        PyErr_Format(PyExc_TypeError, "%s must be a numpy array whose slices are views",
                     name);
        Py_DECREF(v);
        return NULL;
    }
    return v;
}

/* One ABA call: a = aba(model, data, q, qd, f) copied into `out` (n doubles). */
static int call_aba(Loop *self, PyObject *const *args, double *out) {
    PyObject *a = PyObject_Vectorcall(self->aba, args, 5, NULL);
    if (!a) return -1;
    Py_buffer ab;
    Py_ssize_t want[1] = {self->n};
    int r = get_f64(a, "aba's result", &ab, 1, want, 0);
    if (r == 0) {
        memcpy(out, ab.buf, (size_t)self->n * sizeof(double));
        PyBuffer_Release(&ab);
    }
    Py_DECREF(a);
    return r;
}

PyDoc_STRVAR(Loop_run_doc,
"run(x, c, tau, q, work, should_stop=None) -> (k, stopped)\n\n"
"Run up to m samples from the state x = [q; qd] (2n,), changed in place; c (m, n) the\n"
"reference part of the servo law; tau and q (m, n) filled with the applied torque and the\n"
"measured joint angles; work (2n,) scratch (the friction torque and tanh's argument).\n"
"All float64, C-contiguous. should_stop() is polled before every sample. Returns the\n"
"number of samples run and whether should_stop ended the stretch; k < m without a stop\n"
"means the state at sample k is not finite (the Python loop goes on from there).");

static PyObject *Loop_run(Loop *self, PyObject *args, PyObject *kw) {
    static char *names[] = {"x", "c", "tau", "q", "work", "should_stop", NULL};
    PyObject *ox, *oc, *otau, *oq, *ow, *stop = Py_None;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OOOOO|O:run", names, &ox, &oc, &otau, &oq,
                                     &ow, &stop))
        return NULL;
    if (!self->p) {
        PyErr_SetString(PyExc_RuntimeError, "Loop was not initialised");
        return NULL;
    }
    if (stop != Py_None && !PyCallable_Check(stop)) {
        PyErr_SetString(PyExc_TypeError, "should_stop must be None or a callable");
        return NULL;
    }
    if (self->busy) {
        PyErr_SetString(PyExc_RuntimeError, "Loop.run is already running (not re-entrant)");
        return NULL;
    }
    /* busy from here on: nothing the slicing below might run can re-initialise the Loop */
    self->busy = 1;
    const Py_ssize_t n = self->n;
    Py_buffer bx, bc, bt, bq, bw;
    int held = 0;   /* buffers acquired, in the order above */
    PyObject *vq = NULL, *vqd = NULL, *vf = NULL, *vth = NULL, *ret = NULL;
    Py_ssize_t want1[1] = {2 * n}, want2[2] = {-1, n};
    if (get_f64(ox, "x", &bx, 1, want1, 1) < 0) goto done;
    held = 1;
    if (get_f64(oc, "c", &bc, 2, want2, 0) < 0) goto done;
    held = 2;
    Py_ssize_t m = bc.shape[0];
    want2[0] = m;
    if (get_f64(otau, "tau", &bt, 2, want2, 1) < 0) goto done;
    held = 3;
    if (get_f64(oq, "q", &bq, 2, want2, 1) < 0) goto done;
    held = 4;
    if (get_f64(ow, "work", &bw, 1, want1, 1) < 0) goto done;
    held = 5;
    {
        const Py_buffer *w[5] = {&bx, &bt, &bq, &bw, &bc};
        for (int i = 0; i < 4; i++)          /* the written arrays against all others */
            for (int j = i + 1; j < 5; j++)
                if (overlap(w[i], w[j])) {
                    PyErr_SetString(PyExc_ValueError,
                                    "x, c, tau, q and work must not share memory");
                    goto done;
                }
    }
    double *x = bx.buf, *q = x, *qd = x + n, *c = bc.buf, *T = bt.buf, *Q = bq.buf;
    double *f = bw.buf, *th = f + n;
    if (!(vq = view_at(ox, 0, n, "x", q)) || !(vqd = view_at(ox, n, 2 * n, "x", qd)) ||
        !(vf = view_at(ow, 0, n, "work", f)) || !(vth = view_at(ow, n, 2 * n, "work", th)))
        goto done;
    const double *kp = self->p, *kd = kp + n, *visc = kp + 2 * n, *cm = kp + 3 * n,
                 *sk = kp + 4 * n, *lo = kp + 5 * n, *hi = kp + 6 * n;
    double *a = self->p + 7 * n;   /* ABA's result */
    const double ie = self->inv_eps, h = self->h;
    PyObject *aba_args[5] = {self->model, self->data, vq, vqd, vf};
    PyObject *tanh_args[2] = {vth, vth};
    int stopped = 0, failed = 0;
    Py_ssize_t k = 0;
    for (; k < m; k++) {
        int finite = 1;
        for (Py_ssize_t j = 0; j < 2 * n; j++) finite &= isfinite(x[j]) != 0;
        if (!finite) break;               /* the Python loop takes over at this sample */
        if (stop != Py_None) {
            PyObject *r = PyObject_CallNoArgs(stop);
            if (!r) { failed = 1; break; }
            int t = PyObject_IsTrue(r);
            Py_DECREF(r);
            if (t < 0) { failed = 1; break; }
            if (t) { stopped = 1; break; }
        }
        if (k > 0 && k % YIELD_EVERY == 0) {
            if (PyErr_CheckSignals() < 0) { failed = 1; break; }
            Py_BEGIN_ALLOW_THREADS
            Py_END_ALLOW_THREADS
        }
        double *ck = c + k * n, *u = T + k * n;
        for (Py_ssize_t j = 0; j < n; j++) th[j] = qd[j] * ie + 0.0;
        for (Py_ssize_t j = 0; j < n; j++) {
            double v = ck[j] - ((kp[j] * q[j] + kd[j] * qd[j]) + 0.0);
            v = (v > lo[j] || isnan(v)) ? v : lo[j];
            v = (v < hi[j] || isnan(v)) ? v : hi[j];
            u[j] = v;
        }
        memcpy(Q + k * n, q, (size_t)n * sizeof(double));
        PyObject *r = PyObject_Vectorcall(self->tanh, tanh_args, 2, NULL);
        if (!r) { failed = 1; break; }
        Py_DECREF(r);
        for (Py_ssize_t j = 0; j < n; j++) {
            double fr = (visc[j] * qd[j] + 0.0) + cm[j] * th[j];
            if (self->skew) fr = fr + sk[j] * fabs(th[j]);
            f[j] = u[j] - fr;
        }
        for (int s = 0; s < self->substeps; s++) {
            if (call_aba(self, aba_args, a) < 0) { failed = 1; break; }
            for (Py_ssize_t j = 0; j < n; j++) qd[j] = qd[j] + a[j] * h;
            for (Py_ssize_t j = 0; j < n; j++) q[j] = q[j] + qd[j] * h;
        }
        if (failed) break;
    }
    if (!failed) ret = Py_BuildValue("(nO)", k, stopped ? Py_True : Py_False);
done:
    self->busy = 0;
    Py_XDECREF(vq);
    Py_XDECREF(vqd);
    Py_XDECREF(vf);
    Py_XDECREF(vth);
    Py_buffer *bs[5] = {&bx, &bc, &bt, &bq, &bw};
    for (int i = 0; i < held; i++) PyBuffer_Release(bs[i]);
    return ret;
}

static PyMethodDef Loop_methods[] = {
    {"run", (PyCFunction)(void (*)(void))Loop_run, METH_VARARGS | METH_KEYWORDS, Loop_run_doc},
    {NULL, NULL, 0, NULL}};

PyDoc_STRVAR(Loop_doc,
"Loop(kp, kd, viscous, coulomb_mean, coulomb_skew, inv_eps, lo, hi, h, substeps, tanh,\n"
"     aba, model, data)\n\n"
"The servo law and the plant's semi-implicit Euler step (see the module notes). The (n,)\n"
"float64 arrays are copied; coulomb_skew is None for symmetric Coulomb friction; h the\n"
"substep (s); tanh numpy.tanh and aba pinocchio.aba with the plant's model and data.");

static PyTypeObject LoopType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "robolang.control._servoloop.Loop",
    .tp_basicsize = sizeof(Loop),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_doc = Loop_doc,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Loop_init,
    .tp_dealloc = (destructor)Loop_dealloc,
    .tp_traverse = (traverseproc)Loop_traverse,
    .tp_clear = (inquiry)Loop_clear,
    .tp_methods = Loop_methods,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "robolang.control._servoloop",
    "The servo loop of robolang.control.servo.ServoLoop, compiled (optional; see Loop).", -1,
    NULL};

PyMODINIT_FUNC PyInit__servoloop(void) {
    if (PyType_Ready(&LoopType) < 0) return NULL;
    if (!ndarray_type) {
        PyObject *np = PyImport_ImportModule("numpy");
        if (!np) return NULL;
        PyObject *t = PyObject_GetAttrString(np, "ndarray");
        Py_DECREF(np);
        if (!t) return NULL;
        if (!PyType_Check(t)) {
            Py_DECREF(t);
            PyErr_SetString(PyExc_ImportError, "numpy.ndarray is not a type");
            return NULL;
        }
        ndarray_type = (PyTypeObject *)t;   /* kept for the life of the process */
    }
    PyObject *mod = PyModule_Create(&module);
    if (!mod) return NULL;
    if (PyModule_AddIntConstant(mod, "API_VERSION", API_VERSION) < 0 ||
        PyModule_AddObjectRef(mod, "Loop", (PyObject *)&LoopType) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
