r"""The C of ``native.c`` that makes its calls fast (assembled by :mod:`pps3_pin.codegen.extension`).

- :data:`THREADS`: large batches (``2 * MIN_SLICE`` samples or more) on several threads (``run_many``: each
  thread takes chunks of ``CHUNK`` consecutive samples from a shared counter until none is left, so a thread
  slowed down by other processes does less, and the call does not wait for a thread that has taken none;
  every sample is computed alone, so the results do not depend on the number of threads), ``threads()``
  and ``set_threads(n)``;
- :data:`ENTRY`: the type ``Entry``, a Python callable that *is* :func:`pps3_pin.closed_form.kernel.inverse_dynamics`
  or ``forward_dynamics`` while the compiled back end is selected at import. It takes the Python
  function's arguments ``(qa, dqa, x, params=None)``; when the kernel's ``_native`` is this module, the
  kernel's ``_last`` names ``params`` (by identity) and the arrays are float64 C-contiguous arrays of one
  shape (..., 3), it runs the compiled entry without a Python frame (one (3,) sample straight to the inline
  kernel); every other call goes to the Python function it wraps (``__wrapped__``), which behaves as before.
"""

THREADS = r"""
/* Batches of at least 2 * MIN_SLICE samples run on up to n_threads threads (POSIX threads with GCC or Clang's
 * atomics; elsewhere one): the calling thread and the ones it starts take chunks of CHUNK consecutive samples
 * from a shared counter until none is left, so a thread slowed down by other processes takes fewer chunks, and
 * the call returns once every chunk is done, without waiting for a thread that has not taken any (it finds
 * none left and ends). Each sample is computed alone, so the results are the same for every split. */
#define MIN_SLICE 4096 /* measured: starting and joining a thread costs ~40 us; 8192 samples on 2 threads take 0.72x */
#define CHUNK 2048     /* samples a chunk (whole blocks) */
#define MAX_THREADS 64
#if (defined(__unix__) || defined(__APPLE__)) && (defined(__GNUC__) || defined(__clang__))
#include <pthread.h>
#include <sched.h>
#include <unistd.h>
#define HAVE_THREADS 1
#endif

typedef void (*many_fn)(const double *restrict k, const double *const *xs, double *restrict out, npy_intp n);

static int n_threads = 1; /* threads for large batches: default_threads() at import, set_threads() */

#ifdef HAVE_THREADS
/* One batch shared by its threads; freed by the last one to let go of it (refs). */
struct work {
    many_fn fn;
    const double *k;
    const double *xs[3];
    int n_arrays, n_out;
    double *out;
    npy_intp n;
    npy_intp next; /* the first sample no thread has taken yet (atomic) */
    npy_intp done; /* samples computed (under lock) */
    int refs;      /* the threads holding the batch (atomic) */
    pthread_mutex_t lock;
    pthread_cond_t finished;
};

static void release_work(struct work *w)
{
    if (__atomic_sub_fetch(&w->refs, 1, __ATOMIC_ACQ_REL) == 0) {
        pthread_mutex_destroy(&w->lock);
        pthread_cond_destroy(&w->finished);
        free(w);
    }
}

/* Take chunks of w until none is left. */
static void take_chunks(struct work *w)
{
    for (;;) {
        const npy_intp lo = __atomic_fetch_add(&w->next, (npy_intp)CHUNK, __ATOMIC_RELAXED);
        if (lo >= w->n) return;
        const npy_intp m = w->n - lo < CHUNK ? w->n - lo : CHUNK;
        const double *xs[3];
        for (int j = 0; j < w->n_arrays; ++j)
            xs[j] = w->xs[j] + 3 * lo;
        w->fn(w->k, xs, w->out + (npy_intp)w->n_out * lo, m);
        pthread_mutex_lock(&w->lock);
        w->done += m;
        if (w->done == w->n) pthread_cond_signal(&w->finished);
        pthread_mutex_unlock(&w->lock);
    }
}

static void *worker(void *arg)
{
    take_chunks((struct work *)arg);
    release_work((struct work *)arg);
    return NULL;
}

/* fn over n samples on `parts` threads (the calling one included); 0 if the batch could not be set up. */
static int run_threads(many_fn fn, const double *k, const double *const *xs, int n_arrays, double *out, int n_out,
                       npy_intp n, npy_intp parts)
{
    struct work *w = (struct work *)malloc(sizeof *w);
    pthread_attr_t attr;
    if (!w) return 0;
    w->fn = fn, w->k = k, w->n_arrays = n_arrays, w->n_out = n_out, w->out = out, w->n = n;
    w->next = 0, w->done = 0, w->refs = 1;
    for (int j = 0; j < n_arrays; ++j)
        w->xs[j] = xs[j];
    if (pthread_mutex_init(&w->lock, NULL) != 0) {
        free(w);
        return 0;
    }
    if (pthread_cond_init(&w->finished, NULL) != 0) {
        pthread_mutex_destroy(&w->lock);
        free(w);
        return 0;
    }
    if (pthread_attr_init(&attr) == 0) {
        pthread_attr_setdetachstate(&attr, PTHREAD_CREATE_DETACHED);
        for (npy_intp p = 1; p < parts; ++p) { /* a thread that cannot be started leaves its chunks to the others */
            pthread_t th;
            __atomic_add_fetch(&w->refs, 1, __ATOMIC_RELAXED);
            if (pthread_create(&th, &attr, worker, w) != 0) __atomic_sub_fetch(&w->refs, 1, __ATOMIC_RELAXED);
        }
        pthread_attr_destroy(&attr);
    }
    take_chunks(w);
    pthread_mutex_lock(&w->lock);
    while (w->done < w->n)
        pthread_cond_wait(&w->finished, &w->lock);
    pthread_mutex_unlock(&w->lock);
    release_work(w);
    return 1;
}
#endif

/* fn over n samples of n_arrays inputs (3 doubles each a sample) into out (n_out doubles a sample), on up to
 * `threads` threads. */
static void run_many(many_fn fn, const double *k, const double *const *xs, int n_arrays, double *out, int n_out,
                     npy_intp n, int threads)
{
#ifdef HAVE_THREADS
    npy_intp parts = n / MIN_SLICE < threads ? n / MIN_SLICE : threads;
    if (parts > 1 && run_threads(fn, k, xs, n_arrays, out, n_out, n, parts)) return;
#endif
    (void)n_arrays, (void)n_out, (void)threads;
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
        const double *k = constants(PyTuple_GET_ITEM(last, 2)); /* read-only: the GIL is held here */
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
        Py_INCREF(last); /* the constants stay alive while a batch runs without the GIL, whatever _last becomes */
        PyObject *out = self->compute(native, call, 4);
        Py_DECREF(last);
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
