/* A study for benchmarks/bench_runtime.py --c-loop (not part of robolang, never imported by it):
 * the servo loop of robolang.control.servo.ServoLoop.run written in C, calling pin.aba and
 * numpy's tanh through Python (numpy's tanh rounds differently from the C library's in the
 * last bit, so the study calls it to give the same numbers). Everything else is the loop's
 * arithmetic one operation at a time, in the same order; compiled with -ffp-contract=off
 * (no fused multiply-add, which would round differently).
 *
 * run(tanh, aba, model, data, x, c, T, Q, Kp, Kd, visc, cmean, ieps, h, lo, hi, substeps,
 *     q, qd, f, th): x (2n,) the state, changed in place; c (m, n) the reference part of the
 * servo law; T, Q (m, n) filled with the torque and q; the rest (n,) float64 arrays,
 * q, qd, f, th work buffers that are handed to aba and tanh.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

#define NBUF 17

static PyObject *run(PyObject *self, PyObject *args) {
    PyObject *tanhf, *aba, *model, *data, *o[NBUF];
    int substeps;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOOOiOOOO", &tanhf, &aba, &model, &data,
                          &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6], &o[7], &o[8],
                          &o[9], &o[10], &o[11], &substeps, &o[12], &o[13], &o[14], &o[15]))
        return NULL;
    o[16] = NULL;
    Py_buffer b[NBUF];
    int got = 0;
    for (; got < 16; got++)
        if (PyObject_GetBuffer(o[got], &b[got], PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS) < 0)
            goto fail;
    double *x = b[0].buf, *c = b[1].buf, *T = b[2].buf, *Q = b[3].buf, *Kp = b[4].buf,
           *Kd = b[5].buf, *v = b[6].buf, *cm = b[7].buf, *ie = b[8].buf, *h = b[9].buf,
           *lo = b[10].buf, *hi = b[11].buf, *q = b[12].buf, *qd = b[13].buf, *f = b[14].buf,
           *th = b[15].buf;
    PyObject *oq = o[12], *oqd = o[13], *of = o[14], *oth = o[15];
    Py_ssize_t n = b[12].len / 8, m = b[1].len / 8 / n;
    memcpy(q, x, n * 8);
    memcpy(qd, x + n, n * 8);
    for (Py_ssize_t k = 0; k < m; k++) {
        double *ck = c + k * n, *u = T + k * n;
        for (Py_ssize_t j = 0; j < n; j++) th[j] = qd[j] * ie[j];
        PyObject *r = PyObject_CallFunctionObjArgs(tanhf, oth, oth, NULL);
        if (!r) goto fail;
        Py_DECREF(r);
        for (Py_ssize_t j = 0; j < n; j++) {
            double kx = Kp[j] * q[j] + Kd[j] * qd[j];
            double uj = ck[j] - kx;
            uj = uj < lo[j] ? lo[j] : uj;
            uj = uj > hi[j] ? hi[j] : uj;
            u[j] = uj;
            Q[k * n + j] = q[j];
            f[j] = uj - (v[j] * qd[j] + cm[j] * th[j]);
        }
        for (int s = 0; s < substeps; s++) {
            PyObject *a = PyObject_CallFunctionObjArgs(aba, model, data, oq, oqd, of, NULL);
            if (!a) goto fail;
            Py_buffer ba;
            if (PyObject_GetBuffer(a, &ba, PyBUF_C_CONTIGUOUS) < 0) { Py_DECREF(a); goto fail; }
            double *ad = ba.buf;
            for (Py_ssize_t j = 0; j < n; j++) {
                qd[j] = qd[j] + ad[j] * h[j];
                q[j] = q[j] + qd[j] * h[j];
            }
            PyBuffer_Release(&ba);
            Py_DECREF(a);
        }
    }
    memcpy(x, q, n * 8);
    memcpy(x + n, qd, n * 8);
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    Py_RETURN_NONE;
fail:
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    return NULL;
}

static PyMethodDef methods[] = {{"run", run, METH_VARARGS, "the servo loop (a study)"},
                                {NULL, NULL, 0, NULL}};
static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "servo_loop_study", NULL, -1, methods};
PyMODINIT_FUNC PyInit_servo_loop_study(void) { return PyModule_Create(&module); }
