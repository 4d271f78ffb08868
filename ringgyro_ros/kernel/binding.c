/*
 * binding.c -- the Python module _ringkernel: buffers in, numerics out, nothing else.
 *
 * The numerics (rg_carrier.c, the envelope's rg_envelope*.c and rg_affine.c, rg_controller.c,
 * rg_csv.c) take only C buffers and scalars; this file turns Python buffers into them, checks every
 * size once against the layouts of rg_fields.h, releases the GIL while the steppers run, and exports
 * the layouts by name (field name tables, enum values) so that Python never writes an offset
 * (ringgyro_ros.kernel reads them).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

#include "rg_csv.h"
#include "rg_fields.h"
#include "rg_rng.h"
#include "rg_steppers.h"

/* ---- buffers ---------------------------------------------------------------------------------- */

typedef struct {
    Py_buffer views[16];
    int n;
} buffers;

static void release(buffers *b)
{
    while (b->n > 0)
        PyBuffer_Release(&b->views[--b->n]);
}

/* a C-contiguous float64 buffer of obj, or NULL (with the exception set); length in *len (doubles) */
static double *get_f64(buffers *b, PyObject *obj, int writable, const char *name, Py_ssize_t *len)
{
    Py_buffer *view = &b->views[b->n];
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) != 0)
        return NULL;
    ++b->n;
    if (view->itemsize != 8 || !view->format || strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous float64 buffer", name);
        return NULL;
    }
    *len = view->len / 8;
    return (double *)view->buf;
}

static int size_error(const char *what)
{
    PyErr_Format(PyExc_ValueError, "_ringkernel: %s does not match the layout", what);
    return -1;
}

/* the optional specific force (m, 3) at the m breakpoints into *f (NULL for None); 0, or -1 with the error */
static int get_force(buffers *b, PyObject *obj, Py_ssize_t m, double **f)
{
    Py_ssize_t len;
    *f = NULL;
    if (obj == Py_None)
        return 0;
    if ((*f = get_f64(b, obj, 0, "input_f", &len)) == NULL)
        return -1;
    if (len != 3 * m)
        return size_error("input_f");
    return 0;
}

/* the sample instants: finite, non-decreasing, up to a finite t_end; -1 with the error set otherwise */
static int check_marks(const double *marks, Py_ssize_t lk, double t_end)
{
    for (Py_ssize_t k = 0; k < lk; ++k) {
        if (!(isfinite(marks[k]) && (k == 0 || marks[k] >= marks[k - 1]) && marks[k] <= t_end)) {
            PyErr_SetString(PyExc_ValueError, "_ringkernel: marks must increase up to t_end");
            return -1;
        }
    }
    if (!isfinite(t_end)) return size_error("t_end");
    return 0;
}

static PyObject *status_result(int status)
{
    switch (status) {
    case 0:
        Py_RETURN_NONE;
    case RG_ERR_PROPAGATOR:
        PyErr_SetString(PyExc_ValueError, "_ringkernel: a ring's rate left the propagators it was given");
        return NULL;
    case RG_ERR_INPUT:
        PyErr_SetString(PyExc_ValueError, "_ringkernel: input breakpoints must be finite and non-decreasing");
        return NULL;
    default:
        PyErr_SetString(PyExc_ValueError, "_ringkernel: a stepper or controller state is out of its range");
        return NULL;
    }
}

/* ---- carrier ---------------------------------------------------------------------------------- */

PyDoc_STRVAR(carrier_advance_doc,
             "carrier_advance(params, electrodes, state, boxcar, ctrl, mats, input_t, input_w, t_end, marks, rows,\n"
             "                raw, raw_n, input_f, threads)\n\n"
             "Advance N carrier rings to t_end (rg_steppers.h). params (NPARAM, N), electrodes (N, ne, NELECTRODE),\n"
             "state (NCARRIER, N), boxcar (N, spc + 1, 4), ctrl (NCTRL, N), mats (N, nkey, MATS_LEN), input_t (m,),\n"
             "input_w (m, 3), marks (k,), rows (N, k, NROW); raw (N, cap, 5) and raw_n (N,) or None; input_f (m, 3)\n"
             "the body specific force at the breakpoints [m/s^2], or None; threads (1 ... MAX_THREADS) share the\n"
             "rings, with results that do not depend on how many.");

/* the thread count of a stepper call: 0, or -1 with the error set */
static int check_threads(int threads)
{
    if (threads < 1 || threads > RG_MAX_THREADS) {
        PyErr_Format(PyExc_ValueError, "_ringkernel: threads must be 1 to %d", RG_MAX_THREADS);
        return -1;
    }
    return 0;
}

static PyObject *py_carrier_advance(PyObject *self, PyObject *args)
{
    PyObject *o[13];
    double t_end;
    int threads;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOOOdOOOOOi", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6], &o[7], &t_end,
                          &o[8], &o[9], &o[10], &o[11], &o[12], &threads) ||
        check_threads(threads) < 0)
        return NULL;
    buffers b = {.n = 0};
    PyObject *result = NULL;
    Py_ssize_t lp, le, ls, lb, lc, lm, lt, lw, lk, lr, lraw = 0, lrn = 0;
    double *params = get_f64(&b, o[0], 0, "params", &lp);
    double *el = params ? get_f64(&b, o[1], 0, "electrodes", &le) : NULL;
    double *state = el ? get_f64(&b, o[2], 1, "state", &ls) : NULL;
    double *boxcar = state ? get_f64(&b, o[3], 1, "boxcar", &lb) : NULL;
    double *ctrl = boxcar ? get_f64(&b, o[4], 1, "ctrl", &lc) : NULL;
    double *mats = ctrl ? get_f64(&b, o[5], 0, "mats", &lm) : NULL;
    double *in_t = mats ? get_f64(&b, o[6], 0, "input_t", &lt) : NULL;
    double *in_w = in_t ? get_f64(&b, o[7], 0, "input_w", &lw) : NULL;
    double *marks = in_w ? get_f64(&b, o[8], 0, "marks", &lk) : NULL;
    double *rows = marks ? get_f64(&b, o[9], 1, "rows", &lr) : NULL;
    double *raw = NULL, *raw_n = NULL, *in_f = NULL;
    if (rows == NULL || get_force(&b, o[12], lt, &in_f) != 0)
        goto done;
    if (o[10] != Py_None) {
        if ((raw = get_f64(&b, o[10], 1, "raw", &lraw)) == NULL ||
            (raw_n = get_f64(&b, o[11], 1, "raw_n", &lrn)) == NULL)
            goto done;
    }
    {
        const Py_ssize_t n = lp / RG_NPARAM;
        if (n < 1 || lp != n * RG_NPARAM) {
            size_error("params");
            goto done;
        }
        const Py_ssize_t ne = le / (n * RG_NELECTRODE);
        const Py_ssize_t spc = lb / (n * 4) - 1;
        const Py_ssize_t nkey = lm / (n * RG_MATS_LEN);
        const Py_ssize_t raw_cap = raw ? lraw / (n * 5) : 0;
        if (le != n * ne * RG_NELECTRODE) { size_error("electrodes"); goto done; }
        if (ls != n * RG_NCARRIER) { size_error("state"); goto done; }
        if (spc < 2 || lb != n * (spc + 1) * 4) { size_error("boxcar"); goto done; }
        if (lc != n * RG_NCTRL) { size_error("ctrl"); goto done; }
        if (nkey < 1 || lm != n * nkey * RG_MATS_LEN) { size_error("mats"); goto done; }
        if (lw != 3 * lt) { size_error("input_w"); goto done; }
        if (lr != n * lk * RG_NROW) { size_error("rows"); goto done; }
        if (raw && (lraw != n * raw_cap * 5 || lrn != n)) { size_error("raw"); goto done; }
        if (check_marks(marks, lk, t_end) < 0) goto done;
        rg_input input = {in_t, in_w, in_f, lt};
        rg_marks mk = {marks, lk};
        int status;
        Py_BEGIN_ALLOW_THREADS
        status = rg_carrier_advance(n, params, el, ne, state, boxcar, spc, ctrl, mats, nkey, input, t_end, mk, rows,
                                    raw, raw_cap, raw_n, threads);
        Py_END_ALLOW_THREADS
        result = status_result(status);
    }
done:
    release(&b);
    return result;
}

/* ---- envelope --------------------------------------------------------------------------------- */

PyDoc_STRVAR(envelope_advance_doc,
             "envelope_advance(params, electrodes, state, ctrl, cache, input_t, input_w, t_end, marks, rows, counts,\n"
             "                 threads, input_f)\n\n"
             "Advance N envelope rings to t_end (rg_steppers.h). params (NPARAM, N), electrodes (N, ne, NELECTRODE),\n"
             "state (NENVELOPE, N), ctrl (NCTRL, N), cache (N, ENVELOPE_CACHE_LEN), input_t (m,), input_w (m, 3),\n"
             "marks (k,), rows (N, k, NROW); counts (N, 4) receives steps, fast steps, anchors, linearisations, or None;\n"
             "threads (1 ... MAX_THREADS) share the rings, with results that do not depend on how many; input_f (m, 3)\n"
             "the body specific force at the breakpoints [m/s^2], or None.");

static PyObject *py_envelope_advance(PyObject *self, PyObject *args)
{
    PyObject *o[11];
    double t_end;
    int threads;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOOOOdOOOiO", &o[0], &o[1], &o[2], &o[3], &o[9], &o[4], &o[5], &t_end, &o[6],
                          &o[7], &o[8], &threads, &o[10]) ||
        check_threads(threads) < 0)
        return NULL;
    buffers b = {.n = 0};
    PyObject *result = NULL;
    Py_ssize_t lp, le, ls, lc, lcache, lt, lw, lk, lr, lsd = 0;
    double *params = get_f64(&b, o[0], 0, "params", &lp);
    double *el = params ? get_f64(&b, o[1], 0, "electrodes", &le) : NULL;
    double *state = el ? get_f64(&b, o[2], 1, "state", &ls) : NULL;
    double *ctrl = state ? get_f64(&b, o[3], 1, "ctrl", &lc) : NULL;
    double *cache = ctrl ? get_f64(&b, o[9], 1, "cache", &lcache) : NULL;
    double *in_t = cache ? get_f64(&b, o[4], 0, "input_t", &lt) : NULL;
    double *in_w = in_t ? get_f64(&b, o[5], 0, "input_w", &lw) : NULL;
    double *marks = in_w ? get_f64(&b, o[6], 0, "marks", &lk) : NULL;
    double *rows = marks ? get_f64(&b, o[7], 1, "rows", &lr) : NULL;
    double *steps = NULL, *in_f = NULL;
    if (rows == NULL || get_force(&b, o[10], lt, &in_f) != 0)
        goto done;
    if (o[8] != Py_None && (steps = get_f64(&b, o[8], 1, "counts", &lsd)) == NULL)
        goto done;
    {
        const Py_ssize_t n = lp / RG_NPARAM;
        if (n < 1 || lp != n * RG_NPARAM) { size_error("params"); goto done; }
        const Py_ssize_t ne = le / (n * RG_NELECTRODE);
        if (le != n * ne * RG_NELECTRODE) { size_error("electrodes"); goto done; }
        if (ls != n * RG_NENVELOPE) { size_error("state"); goto done; }
        if (lc != n * RG_NCTRL) { size_error("ctrl"); goto done; }
        if (lcache != n * RG_ENVLIN_LEN) { size_error("cache"); goto done; }
        if (lw != 3 * lt) { size_error("input_w"); goto done; }
        if (lr != n * lk * RG_NROW) { size_error("rows"); goto done; }
        if (steps && lsd != 4 * n) { size_error("counts"); goto done; }
        if (check_marks(marks, lk, t_end) < 0) goto done;
        rg_input input = {in_t, in_w, in_f, lt};
        rg_marks mk = {marks, lk};
        int status;
        Py_BEGIN_ALLOW_THREADS
        status = rg_envelope_advance(n, params, el, ne, state, ctrl, cache, input, t_end, mk, rows, steps, threads);
        Py_END_ALLOW_THREADS
        result = status_result(status);
    }
done:
    release(&b);
    return result;
}

/* ---- random numbers ---------------------------------------------------------------------------- */

PyDoc_STRVAR(normals_doc,
             "normals(state, out) -> None\n\n"
             "Fill out (n,) float64 with the kernel's standard normal deviates from the xoshiro256** state\n"
             "(4,) float64 (uint64 bit patterns), which advances: the deviates the steppers draw (tests).");

static PyObject *py_normals(PyObject *self, PyObject *args)
{
    PyObject *o_s, *o_out, *result = NULL;
    buffers b = {.n = 0};
    Py_ssize_t ls, lo;
    (void)self;
    if (!PyArg_ParseTuple(args, "OO", &o_s, &o_out))
        return NULL;
    double *slots = get_f64(&b, o_s, 1, "state", &ls);
    double *out = slots ? get_f64(&b, o_out, 1, "out", &lo) : NULL;
    if (out == NULL)
        goto cleanup;
    if (ls != 4) {
        size_error("state (4 slots)");
        goto cleanup;
    }
    uint64_t s[4];
    rg_rng_get(s, slots);
    for (Py_ssize_t k = 0; k < lo; ++k)
        out[k] = rg_normal(s);
    rg_rng_put(s, slots);
    result = Py_None;
    Py_INCREF(result);
cleanup:
    release(&b);
    return result;
}

PyDoc_STRVAR(noise_factor_doc,
             "noise_factor(L, T, out) -> bool\n\n"
             "The envelope fast step's noise (rg_affine_noise_factor): for z' = L z + w, L (16,) float64 row-major\n"
             "4 x 4 and w unit white noise on each component, the lower Cholesky factor of the joint covariance of\n"
             "(z(T), the mean of z over [0, T]) into out (64,) float64, 8 x 8 row-major; False if it is not\n"
             "positive definite (tests).");

static PyObject *py_noise_factor(PyObject *self, PyObject *args)
{
    PyObject *o_l, *o_out, *result = NULL;
    double T;
    buffers b = {.n = 0};
    Py_ssize_t ll, lo;
    (void)self;
    if (!PyArg_ParseTuple(args, "OdO", &o_l, &T, &o_out))
        return NULL;
    double *l = get_f64(&b, o_l, 0, "L", &ll);
    double *out = l ? get_f64(&b, o_out, 1, "out", &lo) : NULL;
    if (out == NULL)
        goto cleanup;
    if (ll != 16 || lo != 64 || !(T > 0.0 && isfinite(T))) {
        size_error("L (16), T > 0 or out (64)");
        goto cleanup;
    }
    result = PyBool_FromLong(rg_affine_noise_factor(l, T, out));
cleanup:
    release(&b);
    return result;
}

/* ---- CSV -------------------------------------------------------------------------------------- */

PyDoc_STRVAR(format_rows_doc,
             "format_rows(values, formats, names) -> bytes\n\n"
             "CSV text of values (n, m) float64, one line per row: column j as formats[j] says\n"
             "(0: 9 significant digits like %.9g; 1: 9 decimals like %.9f; 2: names[int(value)]).");

static PyObject *py_format_rows(PyObject *self, PyObject *args)
{
    PyObject *o_v, *o_f, *o_names, *result = NULL;
    const char **names = NULL;
    Py_ssize_t *name_len = NULL, nnames = 0, lv, lf;
    buffers b = {.n = 0};
    (void)self;
    if (!PyArg_ParseTuple(args, "OOO!", &o_v, &o_f, &PyTuple_Type, &o_names))
        return NULL;
    double *v = get_f64(&b, o_v, 0, "values", &lv);
    double *f = v ? get_f64(&b, o_f, 0, "formats", &lf) : NULL;
    if (f == NULL)
        goto cleanup;
    nnames = PyTuple_GET_SIZE(o_names);
    names = PyMem_Malloc(sizeof(char *) * (size_t)(nnames + 1));
    name_len = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(nnames + 1));
    if (!names || !name_len) {
        PyErr_NoMemory();
        goto cleanup;
    }
    Py_ssize_t longest = 0;
    for (Py_ssize_t i = 0; i < nnames; ++i) {
        names[i] = PyUnicode_AsUTF8AndSize(PyTuple_GET_ITEM(o_names, i), &name_len[i]);
        if (!names[i])
            goto cleanup;
        if (name_len[i] > longest)
            longest = name_len[i];
    }
    {
        const Py_ssize_t m = lf;
        if (m == 0 || lv % m != 0) {
            PyErr_SetString(PyExc_ValueError, "format_rows: values must have as many columns as formats");
            goto cleanup;
        }
        const Py_ssize_t n = lv / m;
        for (Py_ssize_t j = 0; j < m; ++j) {
            if (!(f[j] == RG_FMT_SIG9 || f[j] == RG_FMT_FIXED9 || f[j] == RG_FMT_NAME)) {
                PyErr_SetString(PyExc_ValueError, "format_rows: unknown column format");
                goto cleanup;
            }
        }
        const Py_ssize_t per = 32 > longest + 2 ? 32 : longest + 2;
        result = PyBytes_FromStringAndSize(NULL, n * m * per + 1);
        if (!result)
            goto cleanup;
        char *o = PyBytes_AS_STRING(result);
        for (Py_ssize_t r = 0; r < n; ++r) {
            for (Py_ssize_t j = 0; j < m; ++j) {
                if (j)
                    *o++ = ',';
                o = rg_csv_value(o, v[r * m + j], (int)f[j], names, name_len, nnames);
            }
            *o++ = '\n';
        }
        if (_PyBytes_Resize(&result, o - PyBytes_AS_STRING(result)) < 0)
            result = NULL;
    }
cleanup:
    PyMem_Free(names);
    PyMem_Free(name_len);
    release(&b);
    return result;
}

/* ---- the module: functions, and every layout by name ------------------------------------------ */

static PyMethodDef methods[] = {
    {"carrier_advance", py_carrier_advance, METH_VARARGS, carrier_advance_doc},
    {"envelope_advance", py_envelope_advance, METH_VARARGS, envelope_advance_doc},
    {"format_rows", py_format_rows, METH_VARARGS, format_rows_doc},
    {"normals", py_normals, METH_VARARGS, normals_doc},
    {"noise_factor", py_noise_factor, METH_VARARGS, noise_factor_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_ringkernel",
    "C numerics of the ring gyroscope: the carrier and envelope steppers and the loops (see ringgyro_ros.kernel).",
    -1, methods, NULL, NULL, NULL, NULL,
};

/* a tuple of (name, description) pairs */
#define RG_NAME_PAIR(name, doc) #name, doc,
static int add_fields(PyObject *m, const char *attr, const char *const *pairs, size_t n, size_t expect)
{
    if (n != expect) {
        PyErr_Format(PyExc_ImportError, "_ringkernel: %s has %zu names for %zu fields", attr, n, expect);
        return -1;
    }
    PyObject *t = PyTuple_New((Py_ssize_t)n);
    if (!t)
        return -1;
    for (size_t i = 0; i < n; ++i) {
        PyObject *item = Py_BuildValue("(ss)", pairs[2 * i], pairs[2 * i + 1]);
        if (!item) {
            Py_DECREF(t);
            return -1;
        }
        PyTuple_SET_ITEM(t, (Py_ssize_t)i, item);
    }
    return PyModule_AddObject(m, attr, t) < 0 ? (Py_DECREF(t), -1) : 0;
}

#define RG_ENUM_PAIR(name, value) #name, (long)value,
static int add_enum(PyObject *m, const char *attr, const char *const *names, const long *values, size_t n)
{
    PyObject *d = PyDict_New();
    if (!d)
        return -1;
    for (size_t i = 0; i < n; ++i) {
        PyObject *v = PyLong_FromLong(values[i]);
        if (!v || PyDict_SetItemString(d, names[i], v) < 0) {
            Py_XDECREF(v);
            Py_DECREF(d);
            return -1;
        }
        Py_DECREF(v);
    }
    return PyModule_AddObject(m, attr, d) < 0 ? (Py_DECREF(d), -1) : 0;
}

#define RG_ENUM_NAME(name, value) #name,
#define RG_ENUM_VALUE(name, value) value,
#define FIELDS(list, attr, type)                                                                          \
    do {                                                                                                  \
        static const char *const pairs[] = {list(RG_NAME_PAIR)};                                          \
        if (add_fields(m, attr, pairs, sizeof pairs / sizeof pairs[0] / 2, RG_COUNT_FIELDS(type)) < 0)     \
            goto fail;                                                                                    \
    } while (0)
#define ENUM(list, attr)                                                                                  \
    do {                                                                                                  \
        static const char *const names[] = {list(RG_ENUM_NAME)};                                          \
        static const long values[] = {list(RG_ENUM_VALUE)};                                               \
        if (add_enum(m, attr, names, values, sizeof names / sizeof names[0]) < 0)                         \
            goto fail;                                                                                    \
    } while (0)
#define RG_SAT_LIST(X) X(agc, RG_SAT_AGC) X(forcer, RG_SAT_FORCER) X(pll, RG_SAT_PLL)
#define RG_MAT_LIST(X)                                                                                    \
    X(L, 16 * RG_MAT_L) X(E, 16 * RG_MAT_E) X(E2, 16 * RG_MAT_E2) X(Q, 16 * RG_MAT_Q) X(F1, 16 * RG_MAT_F1)     \
    X(F2, 16 * RG_MAT_F2) X(F3, 16 * RG_MAT_F3) X(B, RG_OFF_B) X(P, RG_OFF_P) X(P2, RG_OFF_P2)                \
    X(UR, RG_OFF_UR) X(UI, RG_OFF_UI) X(length, RG_MATS_LEN)

PyMODINIT_FUNC PyInit__ringkernel(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    rg_csv_init();
    rg_rng_init();
    FIELDS(RG_PARAM_FIELDS, "PARAM_FIELDS", rg_params);
    FIELDS(RG_ELECTRODE_FIELDS, "ELECTRODE_FIELDS", rg_electrode);
    FIELDS(RG_CTRL_FIELDS, "CTRL_FIELDS", rg_ctrl);
    FIELDS(RG_CARRIER_FIELDS, "CARRIER_FIELDS", rg_carrier);
    FIELDS(RG_ENVELOPE_FIELDS, "ENVELOPE_FIELDS", rg_envelope);
    FIELDS(RG_ROW_FIELDS, "ROW_FIELDS", rg_row);
    ENUM(RG_DRIVE_MODES, "DRIVE_MODES");
    ENUM(RG_SENSE_MODES, "SENSE_MODES");
    ENUM(RG_STOPS, "STOPS");
    ENUM(RG_SAT_LIST, "SAT_BITS");
    ENUM(RG_MAT_LIST, "MATS");
    if (PyModule_AddObject(m, "CHUNK_RATE_CHANGE_RAD_S", PyFloat_FromDouble(RG_CHUNK_RATE_CHANGE)) < 0 ||
        PyModule_AddIntConstant(m, "ENVELOPE_CACHE_LEN", RG_ENVLIN_LEN) < 0 ||
        PyModule_AddIntConstant(m, "MAX_THREADS", RG_MAX_THREADS) < 0)
        goto fail;
    return m;
fail:
    Py_DECREF(m);
    return NULL;
}
