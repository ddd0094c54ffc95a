/* The least-cost 8-connected path on a grid of cell costs: an A* search.
 *
 * sngnn_ros._grid_astar.search(costs, height, width, start, goal, cheapest) with `costs` a
 * C-contiguous buffer of height * width doubles (row-major; a cell that is not finite or
 * is negative is impassable), `start` and `goal` flat cell indices (row * width + col)
 * and `cheapest` >= 0 no more than any passable cell's cost. A step between neighbours
 * costs its length (1, or sqrt(2) on a diagonal) times the mean of the two cells' costs, as in
 * scikit-image's MCP_Geometric. The heuristic, cheapest times the octile distance to the
 * goal, never exceeds the cost that remains, and falls by at most a step's cost from a
 * cell to its neighbour, so the first time the goal is taken off the queue its cost is
 * the least there is (to within one quantum of the queue's key).
 *
 * Every choice is fixed by a total order, so that sngnn_ros.offline.navigate.astar's
 * Python search (the same steps, with heapq) finds the same path cell for cell: the queue
 * gives the entry of least (f in whole quanta, distance off the straight line from the
 * start to the goal, h, cell) (key() and off_line() below); the neighbours are tried row
 * by row, left to right; a cell's cost and parent change only when a way cheaper by more
 * than TIE reaches it, its parent alone when an as cheap way comes from a cell nearer the
 * straight line; a cell taken off the queue once is done.
 *
 * Returns (cells, cost, expanded): the path's flat indices from start to goal, its cost
 * and how many cells were taken off the queue; None when no path joins them.
 */

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <stdlib.h>

typedef struct {
    int64_t f; /* the estimate's cost, in quanta of QUANTUM (key) */
    int64_t off; /* how far off the straight line start-goal (off_line) */
    double h;
    int64_t cell;
} entry;

/* Estimates are compared in whole quanta, so that paths whose costs differ only by
 * rounding (open floor: every cell between two equally cheap ways) tie, and the
 * tie goes to the cell nearest the straight line from the start to the goal, then to the
 * one nearest the goal: the search then runs along that line instead of widening over
 * every equally cheap way. The goal's cost is at most one quantum above the least. */
static const double QUANTUM = 1e-6;

/* Two ways to a cell whose costs differ by no more than this are as cheap (their sums
 * differ by rounding only, e.g. the orders of the same steps on open floor); the
 * cell keeps the one whose last cell lies nearer the straight line from the start to the
 * goal, so that on open floor the path runs along that line instead of as one straight
 * and one diagonal leg. */
static const double TIE = 1e-9;

static int64_t key(double f)
{
    return (int64_t)floor(f / QUANTUM + 0.5);
}

typedef struct {
    entry *items;
    size_t size, cap;
} queue;

static int before(const entry *a, const entry *b)
{
    if (a->f != b->f)
        return a->f < b->f;
    if (a->off != b->off)
        return a->off < b->off;
    if (a->h != b->h)
        return a->h < b->h;
    return a->cell < b->cell;
}

static int push(queue *q, entry e)
{
    if (q->size == q->cap) {
        size_t cap = q->cap ? 2 * q->cap : 1024;
        entry *grown = realloc(q->items, cap * sizeof(entry));
        if (grown == NULL)
            return -1;
        q->items = grown;
        q->cap = cap;
    }
    size_t i = q->size++;
    while (i > 0) {
        size_t up = (i - 1) / 2;
        if (!before(&e, &q->items[up]))
            break;
        q->items[i] = q->items[up];
        i = up;
    }
    q->items[i] = e;
    return 0;
}

static entry pop(queue *q)
{
    entry top = q->items[0], last = q->items[--q->size];
    size_t i = 0;
    for (;;) {
        size_t child = 2 * i + 1;
        if (child >= q->size)
            break;
        if (child + 1 < q->size && before(&q->items[child + 1], &q->items[child]))
            ++child;
        if (!before(&q->items[child], &last))
            break;
        q->items[i] = q->items[child];
        i = child;
    }
    if (q->size > 0)
        q->items[i] = last;
    return top;
}

static const int DR[8] = {-1, -1, -1, 0, 0, 1, 1, 1};
static const int DC[8] = {-1, 0, 1, -1, 1, -1, 0, 1};

static double octile(int64_t r, int64_t c, int64_t gr, int64_t gc, double sqrt2)
{
    int64_t dr = r > gr ? r - gr : gr - r, dc = c > gc ? c - gc : gc - c;
    int64_t hi = dr > dc ? dr : dc, lo = dr > dc ? dc : dr;
    return (double)(hi - lo) + sqrt2 * (double)lo;
}

/* How far cell (r, c) lies off the straight line from the start to the goal (twice the
 * area of their triangle: exact in integers, compared only). */
static int64_t off_line(int64_t r, int64_t c, int64_t sr, int64_t sc, int64_t gr, int64_t gc)
{
    const int64_t x = (gr - sr) * (c - sc) - (gc - sc) * (r - sr);
    return x < 0 ? -x : x;
}

static int passable(double c)
{
    return isfinite(c) && c >= 0.0;
}

/* The search itself (no Python objects): 0 found, 1 no path, -1 out of memory. */
static int astar(const double *cost, int64_t height, int64_t width, int64_t start, int64_t goal,
                 double cheapest, double *g, int64_t *parent, uint8_t *done, double *total,
                 int64_t *expanded)
{
    const double sqrt2 = sqrt(2.0);
    const int64_t gr = goal / width, gc = goal % width, sr = start / width, sc = start % width;
    queue q = {NULL, 0, 0};
    int found = 1;
    for (int64_t i = 0; i < height * width; ++i) {
        g[i] = INFINITY;
        parent[i] = -1;
        done[i] = 0;
    }
    g[start] = 0.0;
    double h0 = cheapest * octile(start / width, start % width, gr, gc, sqrt2);
    if (push(&q, (entry){key(h0), 0, h0, start}) < 0)
        return -1;
    *expanded = 0;
    while (q.size > 0) {
        entry e = pop(&q);
        const int64_t u = e.cell;
        if (done[u])
            continue;
        done[u] = 1;
        ++*expanded;
        if (u == goal) {
            found = 0;
            break;
        }
        const int64_t ur = u / width, uc = u % width;
        for (int k = 0; k < 8; ++k) {
            const int64_t r = ur + DR[k], c = uc + DC[k];
            if (r < 0 || r >= height || c < 0 || c >= width)
                continue;
            const int64_t v = r * width + c;
            if (done[v] || !passable(cost[v]))
                continue;
            const double step = (DR[k] != 0 && DC[k] != 0) ? sqrt2 : 1.0;
            const double gv = g[u] + step * ((cost[u] + cost[v]) * 0.5);
            if (gv < g[v] - TIE) {
                g[v] = gv;
                parent[v] = u;
                const double h = cheapest * octile(r, c, gr, gc, sqrt2);
                if (push(&q, (entry){key(gv + h), off_line(r, c, sr, sc, gr, gc), h, v}) < 0) {
                    free(q.items);
                    return -1;
                }
            } else if (gv <= g[v] + TIE && off_line(ur, uc, sr, sc, gr, gc)
                                                 < off_line(parent[v] / width, parent[v] % width,
                                                            sr, sc, gr, gc)) {
                parent[v] = u; /* as cheap: the way nearer the straight line */
            }
        }
    }
    free(q.items);
    *total = g[goal];
    return found;
}

static PyObject *py_search(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer buf;
    Py_ssize_t height, width, start, goal;
    double cheapest;
    if (!PyArg_ParseTuple(args, "y*nnnnd", &buf, &height, &width, &start, &goal, &cheapest))
        return NULL;
    PyObject *result = NULL;
    double *g = NULL;
    int64_t *parent = NULL;
    uint8_t *done = NULL;
    const double *cost = (const double *)buf.buf;
    if (height < 1 || width < 1 || buf.len != height * width * (Py_ssize_t)sizeof(double)
        || start < 0 || start >= height * width || goal < 0 || goal >= height * width
        || !(cheapest >= 0.0) || !isfinite(cheapest)) {
        PyErr_SetString(PyExc_ValueError, "search: inconsistent sizes, cells or cheapest cost");
        goto out;
    }
    if (!passable(cost[start]) || !passable(cost[goal])) {
        result = Py_None;
        Py_INCREF(result);
        goto out;
    }
    const size_t n = (size_t)(height * width);
    g = malloc(n * sizeof(double));
    parent = malloc(n * sizeof(int64_t));
    done = malloc(n);
    if (g == NULL || parent == NULL || done == NULL) {
        PyErr_NoMemory();
        goto out;
    }
    double total = INFINITY;
    int64_t expanded = 0;
    int found;
    Py_BEGIN_ALLOW_THREADS
    found = astar(cost, height, width, start, goal, cheapest, g, parent, done, &total, &expanded);
    Py_END_ALLOW_THREADS
    if (found < 0) {
        PyErr_NoMemory();
        goto out;
    }
    if (found > 0) {
        result = Py_None;
        Py_INCREF(result);
        goto out;
    }
    Py_ssize_t length = 1;
    for (int64_t v = goal; v != start; v = parent[v])
        ++length;
    PyObject *cells = PyList_New(length);
    if (cells == NULL)
        goto out;
    Py_ssize_t i = length;
    for (int64_t v = goal;; v = parent[v]) {
        PyObject *item = PyLong_FromLongLong((long long)v);
        if (item == NULL) {
            Py_DECREF(cells);
            goto out;
        }
        PyList_SET_ITEM(cells, --i, item);
        if (v == start)
            break;
    }
    result = Py_BuildValue("(NdL)", cells, total, (long long)expanded);
out:
    free(g);
    free(parent);
    free(done);
    PyBuffer_Release(&buf);
    return result;
}

static PyMethodDef methods[] = {
    {"search", py_search, METH_VARARGS,
     "search(costs, height, width, start, goal, cheapest) -> (cells, cost, expanded) | None\n\n"
     "The least-cost 8-connected path from flat cell `start` to `goal` on a C-contiguous\n"
     "float64 buffer of cell costs (see sngnn_ros/csrc/grid_astar.c)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_grid_astar",
    "A* least-cost paths on cell-cost grids for sngnn_ros.offline.navigate.astar.", -1,
    methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__grid_astar(void)
{
    return PyModule_Create(&module);
}
