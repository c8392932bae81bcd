r"""The hand-written C of ``native.c`` around the generated kernels (:mod:`pps3_pin.codegen.extension`).

- :data:`COMMON`: argument checks, the output array, the float entry, the RK4 loop and the split of
  large batches over threads (``run_many``: consecutive slices of whole blocks, one a thread; every
  sample is computed alone, so the results do not depend on the number of threads);
- :data:`ENTRY`: the type ``Entry``, a Python callable that *is* :func:`pps3_pin.closed_form.kernel.inverse_dynamics`
  or ``forward_dynamics`` while the compiled back end is selected at import. It takes the Python
  function's arguments ``(qa, dqa, x, params=None)``; when the kernel's ``_native`` is this module, the
  kernel's ``_last`` names ``params`` (by identity) and the arrays are float64 C-contiguous arrays of one
  shape (..., 3), it runs the compiled entry without a Python frame; every other call goes to the Python
  function it wraps (``__wrapped__``), which behaves as before;
- :data:`TAIL`: the method table and the module's initialisation.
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
/* Batches of at least 2 * MIN_SLICE samples split over up to n_threads threads (POSIX threads; elsewhere one):
 * consecutive slices of whole blocks, the first on the calling thread. Each sample is computed alone, so the
 * results are the same for every number of threads. */
#define MIN_SLICE 8192
#define MAX_THREADS 64
#if defined(__unix__) || defined(__APPLE__)
#include <pthread.h>
#include <sched.h>
#include <unistd.h>
#define HAVE_THREADS 1
#endif

typedef void (*many_fn)(const double *restrict k, const double *const *xs, double *restrict out, npy_intp n);

static int n_threads = 1; /* threads for large batches: default_threads() at import, set_threads() */

struct slice {
    many_fn fn;
    const double *k;
    const double *xs[3];
    double *out;
    npy_intp n;
};

static void *run_slice(void *arg)
{
    struct slice *s = (struct slice *)arg;
    s->fn(s->k, s->xs, s->out, s->n);
    return NULL;
}

/* fn over n samples of n_arrays inputs (3 doubles each a sample) into out (n_out doubles a sample). */
static void run_many(many_fn fn, const double *k, const double *const *xs, int n_arrays, double *out, int n_out,
                     npy_intp n)
{
#ifdef HAVE_THREADS
    npy_intp parts = n / MIN_SLICE < n_threads ? n / MIN_SLICE : n_threads;
    if (parts > 1) {
        struct slice s[MAX_THREADS];
        pthread_t th[MAX_THREADS];
        int started[MAX_THREADS];
        const npy_intp per = (n / parts + BLOCK - 1) / BLOCK * BLOCK;
        npy_intp lo = 0;
        for (npy_intp p = 0; p < parts; ++p) {
            npy_intp m = p == parts - 1 || per > n - lo ? n - lo : per;
            s[p].fn = fn, s[p].k = k, s[p].out = out + n_out * lo, s[p].n = m;
            for (int j = 0; j < n_arrays; ++j)
                s[p].xs[j] = xs[j] + 3 * lo;
            lo += m;
        }
        for (npy_intp p = 1; p < parts; ++p)
            started[p] = pthread_create(&th[p], NULL, run_slice, &s[p]) == 0;
        run_slice(&s[0]);
        for (npy_intp p = 1; p < parts; ++p) {
            if (started[p])
                pthread_join(th[p], NULL);
            else
                run_slice(&s[p]); /* no thread could be started: this slice here */
        }
        return;
    }
#endif
    (void)n_arrays, (void)n_out;
    fn(k, xs, out, n);
}

/* PPS3_THREADS when it is a positive integer, else the number of CPUs this process may run on (1 without
 * threads), at most MAX_THREADS. */
static int default_threads(void)
{
#ifdef HAVE_THREADS
    long count = 0;
    const char *env = getenv("PPS3_THREADS");
    if (env && *env) {
        char *end;
        long v = strtol(env, &end, 10);
        if (*end == '\0' && v >= 1) count = v;
    }
#if defined(__linux__) && defined(CPU_COUNT)
    if (count < 1) {
        cpu_set_t set;
        if (sched_getaffinity(0, sizeof set, &set) == 0) count = CPU_COUNT(&set);
    }
#endif
#ifdef _SC_NPROCESSORS_ONLN
    if (count < 1) count = sysconf(_SC_NPROCESSORS_ONLN);
#endif
    return count < 1 ? 1 : count > MAX_THREADS ? MAX_THREADS : (int)count;
#else
    return 1;
#endif
}

/* threads() -> the number of threads a large batch may use. */
static PyObject *py_threads(PyObject *self, PyObject *unused)
{
    (void)self, (void)unused;
    return PyLong_FromLong(n_threads);
}

/* set_threads(n) -> the previous number; n >= 1 (at most MAX_THREADS, 1 without threads). */
static PyObject *py_set_threads(PyObject *self, PyObject *arg)
{
    long v = PyLong_AsLong(arg);
    int before = n_threads;
    (void)self;
    if (v == -1 && PyErr_Occurred()) return NULL;
    if (v < 1) {
        PyErr_SetString(PyExc_ValueError, "set_threads(): the number of threads must be at least 1");
        return NULL;
    }
#ifdef HAVE_THREADS
    n_threads = v > MAX_THREADS ? MAX_THREADS : (int)v;
#endif
    return PyLong_FromLong(before);
}
"""

ENTRY = r"""
/* Entry: kernel.inverse_dynamics / forward_dynamics as one callable, without a Python frame on the shortest
 * path (see pps3_pin.codegen.extension_c). */
typedef PyObject *(*entry_fn)(PyObject *, PyObject *const *, Py_ssize_t);
typedef void (*one_fn)(const double *restrict k, const double *restrict x, double *restrict o);

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    PyObject *fallback; /* the Python function: every call the shortest path does not take */
    PyObject *globals;  /* the kernel module's namespace: its _native and _last, read at each call */
    PyObject *native;   /* this module: the shortest path runs only while it is the kernel's _native */
    PyObject *name;     /* the function's name */
    PyObject *dict;     /* __dict__ (functools.update_wrapper fills it) */
    entry_fn compute;   /* py_inverse_dynamics or py_forward_dynamics */
    one_fn one;         /* inverse_dynamics_one or forward_dynamics_one: three (3,) arrays */
} Entry;

static PyObject *str_native, *str_last, *str_params;

/* A float64 array of shape (3,), C-contiguous and aligned (the single sample of the entries). */
static int vector3(PyObject *obj)
{
    PyArrayObject *a = (PyArrayObject *)obj;
    return PyArray_CheckExact(obj) && PyArray_NDIM(a) == 1 && PyArray_DIM(a, 0) == 3 && PyArray_TYPE(a) == NPY_DOUBLE &&
           PyArray_ISCARRAY_RO(a);
}

static PyObject *entry_call(PyObject *obj, PyObject *const *args, size_t nargsf, PyObject *kwnames)
{
    Entry *self = (Entry *)obj;
    const Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    PyObject *params = Py_None, *native, *last;
    if (kwnames == NULL) {
        if (nargs == 4) params = args[3];
        else if (nargs != 3) goto fallback;
    } else if (nargs == 3 && PyTuple_GET_SIZE(kwnames) == 1 &&
               (PyTuple_GET_ITEM(kwnames, 0) == str_params ||
                PyUnicode_Compare(PyTuple_GET_ITEM(kwnames, 0), str_params) == 0)) {
        params = args[3];
    } else {
        goto fallback;
    }
    native = PyDict_GetItemWithError(self->globals, str_native); /* borrowed */
    if (native != self->native) goto fallback;
    last = PyDict_GetItemWithError(self->globals, str_last);
    if (!last || !PyTuple_CheckExact(last) || PyTuple_GET_SIZE(last) != 3 || PyTuple_GET_ITEM(last, 0) != params)
        goto fallback;
    {
        const double *k = constants(PyTuple_GET_ITEM(last, 2));
        if (k && vector3(args[0]) && vector3(args[1]) && vector3(args[2])) { /* one sample: straight to NAME_one */
            npy_intp three = 3;
            double x[9];
            Py_INCREF(float64);
            PyObject *out = PyArray_NewFromDescr(&PyArray_Type, float64, 1, &three, NULL, NULL, 0, NULL);
            if (!out) return NULL;
            for (int j = 0; j < 3; ++j)
                for (int c = 0; c < 3; ++c)
                    x[3 * j + c] = ((const double *)PyArray_DATA((PyArrayObject *)args[j]))[c];
            self->one(k, x, (double *)PyArray_DATA((PyArrayObject *)out));
            return out;
        }
        PyObject *call[4] = {PyTuple_GET_ITEM(last, 2), args[0], args[1], args[2]};
        PyObject *out = self->compute(native, call, 4);
        if (out != Py_NotImplemented) return out; /* the result, or NULL with the error */
        Py_DECREF(out);
    }
fallback:
    if (PyErr_Occurred()) PyErr_Clear();
    return PyObject_Vectorcall(self->fallback, args, nargsf, kwnames);
}

static int entry_traverse(PyObject *obj, visitproc visit, void *arg)
{
    Entry *self = (Entry *)obj;
    Py_VISIT(self->fallback);
    Py_VISIT(self->globals);
    Py_VISIT(self->native);
    Py_VISIT(self->name);
    Py_VISIT(self->dict);
    return 0;
}

static int entry_clear(PyObject *obj)
{
    Entry *self = (Entry *)obj;
    Py_CLEAR(self->fallback);
    Py_CLEAR(self->globals);
    Py_CLEAR(self->native);
    Py_CLEAR(self->name);
    Py_CLEAR(self->dict);
    return 0;
}

static void entry_dealloc(PyObject *obj)
{
    PyObject_GC_UnTrack(obj);
    entry_clear(obj);
    Py_TYPE(obj)->tp_free(obj);
}

static PyObject *entry_repr(PyObject *obj)
{
    return PyUnicode_FromFormat("<compiled kernel function %U>", ((Entry *)obj)->name);
}

/* As a function: bound to an instance when read from a class. */
static PyObject *entry_get(PyObject *obj, PyObject *instance, PyObject *type)
{
    (void)type;
    if (instance == NULL || instance == Py_None) return Py_NewRef(obj);
    return PyMethod_New(obj, instance);
}

/* Pickled by name, as a module-level function (its __module__ and __qualname__ name it). */
static PyObject *entry_reduce(PyObject *obj, PyObject *unused)
{
    (void)unused;
    PyObject *qualname = PyObject_GetAttrString(obj, "__qualname__");
    if (qualname == NULL) {
        PyErr_Clear();
        return Py_NewRef(((Entry *)obj)->name);
    }
    return qualname;
}

static PyMethodDef entry_methods[] = {
    {"__reduce__", entry_reduce, METH_NOARGS, NULL},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef entry_getset[] = {
    {"__dict__", PyObject_GenericGetDict, PyObject_GenericSetDict, NULL, NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject EntryType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "pps3_pin.codegen.native.Entry",
    .tp_doc = "A kernel function compiled: the C entry on the shortest path, the wrapped Python function otherwise.",
    .tp_basicsize = sizeof(Entry),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_vectorcall_offset = offsetof(Entry, vectorcall),
    .tp_call = PyVectorcall_Call,
    .tp_dealloc = entry_dealloc,
    .tp_traverse = entry_traverse,
    .tp_clear = entry_clear,
    .tp_repr = entry_repr,
    .tp_descr_get = entry_get,
    .tp_methods = entry_methods,
    .tp_getset = entry_getset,
    .tp_dictoffset = offsetof(Entry, dict),
};

/* entry(name, fallback, globals) -> Entry: "inverse_dynamics" or "forward_dynamics", the Python function it
 * wraps, the kernel module's namespace. */
static PyObject *py_entry(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    entry_fn compute;
    one_fn one;
    Entry *self;
    if (nargs != 3 || !PyUnicode_Check(args[0]) || !PyCallable_Check(args[1]) || !PyDict_Check(args[2])) {
        PyErr_SetString(PyExc_TypeError, "entry() takes a name, a callable and a dict");
        return NULL;
    }
    if (PyUnicode_CompareWithASCIIString(args[0], "inverse_dynamics") == 0)
        compute = py_inverse_dynamics, one = inverse_dynamics_one;
    else if (PyUnicode_CompareWithASCIIString(args[0], "forward_dynamics") == 0)
        compute = py_forward_dynamics, one = forward_dynamics_one;
    else {
        PyErr_Format(PyExc_ValueError, "entry(): no compiled entry %R", args[0]);
        return NULL;
    }
    if (!(self = PyObject_GC_New(Entry, &EntryType))) return NULL;
    self->vectorcall = entry_call;
    self->compute = compute;
    self->one = one;
    self->name = Py_NewRef(args[0]);
    self->fallback = Py_NewRef(args[1]);
    self->globals = Py_NewRef(args[2]);
    self->native = Py_NewRef(module);
    self->dict = NULL;
    PyObject_GC_Track((PyObject *)self);
    return (PyObject *)self;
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


