r"""The C of ``native.c`` that runs large batches on several threads (assembled by :mod:`pps3_pin.codegen.extension`).

:data:`THREADS`: batches of ``2 * MIN_SLICE`` samples or more on up to ``threads()`` threads (``run_many``:
each thread, the calling one included, takes chunks of ``CHUNK`` consecutive samples from a shared counter
until none is left, so a thread slowed down by other processes does less, and the call does not wait for a
thread that has taken none; every sample is computed alone, so the results do not depend on the number of
threads), ``threads()`` and ``set_threads(n)``; the default number is ``PPS3_THREADS`` when it is a positive
integer, else the CPUs the process may run on.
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
