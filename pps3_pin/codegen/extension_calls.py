r"""The C of ``native.c`` that calls the kernel without a Python frame (assembled by :mod:`pps3_pin.codegen.extension`).

:data:`ENTRY`: the type ``Entry``, a Python callable that *is* :func:`pps3_pin.closed_form.backends.inverse_dynamics`
or ``forward_dynamics`` where the compiled back end is selected when they are first looked up. It takes the
Python function's arguments ``(qa, dqa, x, params=None)``; when the back ends' ``_native`` is this module, their
``_last`` names ``params`` (by identity) and the arrays are float64 C-contiguous arrays of one
shape (..., 3), it runs the compiled entry without a Python frame (one (3,) sample straight to the inline
kernel); every other call goes to the Python function it wraps (``__wrapped__``), which behaves as before.
"""

ENTRY = r"""
/* Entry: backends.inverse_dynamics / forward_dynamics as one callable, without a Python frame on the shortest
 * path (see pps3_pin.codegen.extension_c). */
typedef PyObject *(*entry_fn)(PyObject *, PyObject *const *, Py_ssize_t);
typedef void (*one_fn)(const double *restrict k, const double *restrict x, double *restrict o);

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    PyObject *fallback; /* the Python function: every call the shortest path does not take */
    PyObject *globals;  /* the back ends' namespace: its _native and _last, read at each call */
    PyObject *native;   /* this module: the shortest path runs only while it is the back ends' _native */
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
 * wraps, the namespace of pps3_pin.closed_form.backends. */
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
