r"""The hand-written C of ``native.c`` around the generated kernels (:mod:`pps3_pin.codegen.extension`).

- :data:`COMMON`: the argument checks, the output array, the float entry and the RK4 loop;
- :data:`TAIL`: the method table and the module's initialisation.

The threads of large batches are :mod:`pps3_pin.codegen.extension_threads`'s, the ``Entry`` type
:mod:`pps3_pin.codegen.extension_calls`'s.
"""

COMMON = r"""
/* The constants k: a float64 C-contiguous array of N_CONSTANTS; NULL (no error set) otherwise. */
static const double *constants(PyObject *k)
{
    if (!PyArray_CheckExact(k)) return NULL;
    PyArrayObject *a = (PyArrayObject *)k;
    if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_IS_C_CONTIGUOUS(a) || PyArray_SIZE(a) != N_CONSTANTS) return NULL;
    return (const double *)PyArray_DATA(a);
}

/* The number of samples of `count` arrays of one shape (..., 3), float64, C-contiguous and aligned, their
 * data in xs; 0 (no error set) if they are not such arrays, or hold no sample. */
static npy_intp samples(PyObject *const *args, int count, const double **xs)
{
    PyArrayObject *first = (PyArrayObject *)args[0];
    for (int j = 0; j < count; ++j) {
        if (!PyArray_CheckExact(args[j])) return 0;
        PyArrayObject *a = (PyArrayObject *)args[j];
        if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_IS_C_CONTIGUOUS(a) || !PyArray_ISALIGNED(a)) return 0;
        if (j == 0) {
            int nd = PyArray_NDIM(a);
            if (nd < 1 || PyArray_DIM(a, nd - 1) != 3) return 0;
        } else if (!PyArray_SAMESHAPE(a, first)) {
            return 0;
        }
        xs[j] = (const double *)PyArray_DATA(a);
    }
    return PyArray_SIZE(first) / 3;
}

static PyArray_Descr *float64; /* numpy's float64 descriptor, taken at import */

/* A new float64 array shaped like `like` (..., 3) but (..., n_out). */
static PyArrayObject *new_output(PyArrayObject *like, int n_out)
{
    npy_intp shape[NPY_MAXDIMS];
    int nd = PyArray_NDIM(like);
    for (int d = 0; d < nd - 1; ++d)
        shape[d] = PyArray_DIM(like, d);
    shape[nd - 1] = n_out;
    Py_INCREF(float64); /* the reference PyArray_NewFromDescr takes */
    return (PyArrayObject *)PyArray_NewFromDescr(&PyArray_Type, float64, nd, shape, NULL, NULL, 0, NULL);
}

/* forward_dynamics_floats(k, q1, q2, q3, v1, v2, v3, t1, t2, t3) -> (a1, a2, a3), plain floats (SI units). */
static PyObject *py_forward_dynamics_floats(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double x[9], o[3];
    const double *k;
    (void)self;
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "forward_dynamics_floats() takes the constants and 9 floats");
        return NULL;
    }
    if (!(k = constants(args[0]))) {
        PyErr_SetString(PyExc_TypeError, "forward_dynamics_floats(): the constants must be a float64 array");
        return NULL;
    }
    for (int j = 0; j < 9; ++j) {
        x[j] = PyFloat_AsDouble(args[j + 1]);
        if (x[j] == -1.0 && PyErr_Occurred()) return NULL;
    }
    forward_dynamics_one(k, x, o);
    return Py_BuildValue("(ddd)", o[0], o[1], o[2]);
}

/* The piecewise-linear forces at time t (clamped to the first and last interval), as PiecewiseLinear. */
static void forces_at(const double *times, const double *values, const double *slopes, npy_intp n, double t,
                      double f[3])
{
    npy_intp lo = 0, hi = n; /* bisect_right: the first index with times[i] > t */
    while (lo < hi) {
        npy_intp mid = lo + (hi - lo) / 2;
        if (t < times[mid]) hi = mid; else lo = mid + 1;
    }
    npy_intp i = lo - 1 < 0 ? 0 : lo - 1;
    if (i > n - 2) i = n - 2;
    for (int j = 0; j < 3; ++j)
        f[j] = values[3 * i + j] + (t - times[i]) * slopes[3 * i + j];
}

/* RK4 over grid[0..n) from x[0..6), the arithmetic of rk4_step_floats; the number of rows of x filled,
 * stopping after the first state with a joint outside [lo, hi] (m) or not finite. */
static npy_intp rk4_run(const double *k, const double *grid, npy_intp n, double *x, const double *times,
                        const double *values, const double *slopes, npy_intp m, double lo, double hi)
{
    for (npy_intp s = 1; s < n; ++s) {
        const double t = grid[s - 1], h = grid[s] - grid[s - 1], hh = 0.5 * h, h6 = h / 6.0;
        const double *x0 = x + 6 * (s - 1);
        double *x1 = x + 6 * s;
        const double q1 = x0[0], q2 = x0[1], q3 = x0[2], v1 = x0[3], v2 = x0[4], v3 = x0[5];
        double f[3], a1[3], a2[3], a3[3], a4[3], w2[3], w3[3], w4[3], in[9];
        forces_at(times, values, slopes, m, t, f);
        in[0] = q1, in[1] = q2, in[2] = q3, in[3] = v1, in[4] = v2, in[5] = v3, in[6] = f[0], in[7] = f[1], in[8] = f[2];
        forward_dynamics_one(k, in, a1);
        forces_at(times, values, slopes, m, t + hh, f);
        w2[0] = v1 + hh * a1[0], w2[1] = v2 + hh * a1[1], w2[2] = v3 + hh * a1[2];
        in[0] = q1 + hh * v1, in[1] = q2 + hh * v2, in[2] = q3 + hh * v3;
        in[3] = w2[0], in[4] = w2[1], in[5] = w2[2], in[6] = f[0], in[7] = f[1], in[8] = f[2];
        forward_dynamics_one(k, in, a2);
        w3[0] = v1 + hh * a2[0], w3[1] = v2 + hh * a2[1], w3[2] = v3 + hh * a2[2];
        in[0] = q1 + hh * w2[0], in[1] = q2 + hh * w2[1], in[2] = q3 + hh * w2[2];
        in[3] = w3[0], in[4] = w3[1], in[5] = w3[2];
        forward_dynamics_one(k, in, a3);
        forces_at(times, values, slopes, m, t + h, f);
        w4[0] = v1 + h * a3[0], w4[1] = v2 + h * a3[1], w4[2] = v3 + h * a3[2];
        in[0] = q1 + h * w3[0], in[1] = q2 + h * w3[1], in[2] = q3 + h * w3[2];
        in[3] = w4[0], in[4] = w4[1], in[5] = w4[2], in[6] = f[0], in[7] = f[1], in[8] = f[2];
        forward_dynamics_one(k, in, a4);
        int ok = 1;
        for (int j = 0; j < 3; ++j) {
            x1[j] = x0[j] + h6 * (x0[3 + j] + 2.0 * (w2[j] + w3[j]) + w4[j]);
            x1[3 + j] = x0[3 + j] + h6 * (a1[j] + 2.0 * (a2[j] + a3[j]) + a4[j]);
        }
        for (int j = 0; j < 6; ++j)
            ok = ok && x1[j] - x1[j] == 0.0;
        for (int j = 0; j < 3; ++j)
            ok = ok && lo <= x1[j] && x1[j] <= hi;
        if (!ok) return s + 1;
    }
    return n;
}

/* A float64 C-contiguous array of `size` elements (a TypeError naming `what` otherwise). */
static double *checked(PyObject *obj, npy_intp size, int writable, const char *what)
{
    PyArrayObject *a = (PyArrayObject *)obj;
    if (!PyArray_Check(obj) || PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_IS_C_CONTIGUOUS(a) ||
        !PyArray_ISALIGNED(a) || (size >= 0 && PyArray_SIZE(a) != size) || (writable && !PyArray_ISWRITEABLE(a))) {
        PyErr_Format(PyExc_TypeError, "simulate_rk4(): %s must be a float64 C-contiguous array of the right size", what);
        return NULL;
    }
    return (double *)PyArray_DATA(a);
}

/* simulate_rk4(k, grid (n,), x (n, 6), times (m,), values (m, 3), slopes (m - 1, 3), lo, hi) -> rows filled. */
static PyObject *py_simulate_rk4(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "simulate_rk4() takes 8 arguments");
        return NULL;
    }
    const double *k = constants(args[0]);
    if (!k) {
        PyErr_SetString(PyExc_TypeError, "simulate_rk4(): the constants must be a float64 array");
        return NULL;
    }
    const double *grid = checked(args[1], -1, 0, "grid");
    if (!grid) return NULL;
    npy_intp n = PyArray_SIZE((PyArrayObject *)args[1]);
    const double *times = grid ? checked(args[3], -1, 0, "times") : NULL;
    if (!times) return NULL;
    npy_intp m = PyArray_SIZE((PyArrayObject *)args[3]);
    double *x = checked(args[2], 6 * n, 1, "x");
    const double *values = x ? checked(args[4], 3 * m, 0, "values") : NULL;
    const double *slopes = values ? checked(args[5], 3 * (m - 1), 0, "slopes") : NULL;
    if (!slopes) return NULL;
    if (m < 2 || n < 1) {
        PyErr_SetString(PyExc_ValueError, "simulate_rk4(): need at least one grid time and two force samples");
        return NULL;
    }
    double lo = PyFloat_AsDouble(args[6]), hi = PyFloat_AsDouble(args[7]);
    if (PyErr_Occurred()) return NULL;
    npy_intp filled;
    Py_BEGIN_ALLOW_THREADS
    filled = rk4_run(k, grid, n, x, times, values, slopes, m, lo, hi);
    Py_END_ALLOW_THREADS
    return PyLong_FromSsize_t(filled);
}
"""

TAIL = r"""
static PyMethodDef methods[] = {
    {"inverse_dynamics", (PyCFunction)(void (*)(void))py_inverse_dynamics, METH_FASTCALL,
     "inverse_dynamics(k, qa, dqa, ddqa) -> tau (..., 3), N; NotImplemented unless float64 C-contiguous (..., 3) arrays of one shape"},
    {"forward_dynamics", (PyCFunction)(void (*)(void))py_forward_dynamics, METH_FASTCALL,
     "forward_dynamics(k, qa, dqa, tau) -> ddqa (..., 3), m/s^2; NotImplemented as inverse_dynamics"},
    {"mass_matrix", (PyCFunction)(void (*)(void))py_mass_matrix, METH_FASTCALL,
     "mass_matrix(k, qa) -> M~ row-major (..., 9), kg; NotImplemented as inverse_dynamics"},
    {"forward_dynamics_floats", (PyCFunction)(void (*)(void))py_forward_dynamics_floats, METH_FASTCALL,
     "forward_dynamics_floats(k, q1, q2, q3, v1, v2, v3, t1, t2, t3) -> (a1, a2, a3)"},
    {"simulate_rk4", (PyCFunction)(void (*)(void))py_simulate_rk4, METH_FASTCALL,
     "simulate_rk4(k, grid, x, times, values, slopes, lo, hi) -> rows of x filled"},
    {"entry", (PyCFunction)(void (*)(void))py_entry, METH_FASTCALL,
     "entry(name, fallback, globals) -> the compiled kernel function `name` wrapping the Python function `fallback`"},
    {"threads", py_threads, METH_NOARGS, "threads() -> the number of threads a batch of 2 * MIN_SLICE samples or more may use"},
    {"set_threads", py_set_threads, METH_O, "set_threads(n) -> the previous number of threads (n >= 1)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "native",
    .m_doc = "The closed-form kernel compiled from its trace (generated by pps3_pin.codegen.extension).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit_native(void)
{
    import_array();
    n_threads = default_threads();
    if (!(float64 = PyArray_DescrFromType(NPY_DOUBLE))) return NULL;
    if (PyType_Ready(&EntryType) < 0) return NULL;
    if (!(str_native = PyUnicode_InternFromString("_native")) || !(str_last = PyUnicode_InternFromString("_last")) ||
        !(str_params = PyUnicode_InternFromString("params")))
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m && (PyModule_AddIntConstant(m, "N_CONSTANTS", N_CONSTANTS) < 0 ||
              PyModule_AddIntConstant(m, "BLOCK", BLOCK) < 0 ||
              PyModule_AddIntConstant(m, "MIN_SLICE", MIN_SLICE) < 0 ||
              PyModule_AddObjectRef(m, "Entry", (PyObject *)&EntryType) < 0 ||
              PyModule_AddStringConstant(m, "SOURCE_DIGEST", SOURCE_DIGEST) < 0)) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
"""


