"""The CPython extension around the generated C enforcer (``Enforcer(..., backend="c")``).

:data:`EXTENSION` is C source, formatted with the module's name (``{module}``), compiled with
the generated ``deepguard_guard.c`` into one extension module by
:mod:`deepguard.enforcer.native`. Its ``Stepper.step(verdicts, command, speed, human="none")``
takes what :meth:`deepguard.enforcer.Enforcer.step` takes and returns the same
:class:`~deepguard.enforcer.Decision`:

- *the hot path*, all in C: well-formed raw scores (a float for a one-signal guard, or a
  ``dict`` of exactly the spec's signals to floats), a ``tuple``/``list``/``Command`` of three
  finite floats, a finite float speed ≥ 0 and a known human event — exactly the inputs the
  Python runtime reads on its own fast path — are banded by ``dg_band_of_score`` and stepped by
  the generated ``dg_step``;
- *everything else* (a band name, a ``Verdict``, NaN, a missing signal, a bad command, an
  unknown event, …) is read by the Python runtime's own readers (the ``slow`` callable), which
  return the per-signal band codes, the command, a speed of the right zone, the human code and
  the fault note; then the same ``dg_step`` runs. The fault semantics are therefore the Python
  runtime's, by construction, and ``tests/test_native_enforcer.py`` checks every field of every
  decision against it.

The decision is built in C from the Python objects the runtime uses (state names, levels,
modes, band labels, ``Edit`` values, reasons), and ``audit(decision, escalated=…)`` is called
when the step intervened, faulted or changed state, as the Python runtime does; an exception
from it is counted in ``audit_errors``, never raised.
"""

from __future__ import annotations

__all__ = ["EXTENSION"]

EXTENSION = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>
#include "deepguard_guard.h"

typedef struct {
    PyObject_HEAD
    dg_guard guard;
    PyTypeObject *decision_type;
    PyTypeObject *command_type;
    PyObject *names, *levels, *modes, *labels, *edits, *reasons, *signals;
    PyObject *audit, *slow, *kw_escalated;
    PyObject *human_words[3];
    Py_ssize_t audit_errors;
} Stepper;

static void Stepper_dealloc(Stepper *self)
{
    int i;
    Py_XDECREF(self->decision_type);
    Py_XDECREF(self->command_type);
    Py_XDECREF(self->names);
    Py_XDECREF(self->levels);
    Py_XDECREF(self->modes);
    Py_XDECREF(self->labels);
    Py_XDECREF(self->edits);
    Py_XDECREF(self->reasons);
    Py_XDECREF(self->signals);
    Py_XDECREF(self->audit);
    Py_XDECREF(self->slow);
    Py_XDECREF(self->kw_escalated);
    for (i = 0; i < 3; ++i) {
        Py_XDECREF(self->human_words[i]);
    }
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int tuple_of(PyObject *obj, Py_ssize_t n, const char *what)
{
    if (!PyTuple_CheckExact(obj) || (n >= 0 && PyTuple_GET_SIZE(obj) != n)) {
        PyErr_Format(PyExc_ValueError, "%s: expected a tuple of %zd items", what, n);
        return 0;
    }
    return 1;
}

static int Stepper_init(Stepper *self, PyObject *args, PyObject *kwds)
{
    PyObject *decision_type, *command_type, *names, *levels, *modes, *labels, *edits;
    PyObject *reasons, *signals, *audit, *slow;
    static const char *words[3] = {"none", "takeover", "reengage"};
    int i;
    if (kwds != NULL && PyDict_GET_SIZE(kwds)) {
        PyErr_SetString(PyExc_TypeError, "Stepper takes positional arguments only");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "O!O!OOOOOOOOO", &PyType_Type, &decision_type, &PyType_Type,
                          &command_type, &names, &levels, &modes, &labels, &edits, &reasons,
                          &signals, &audit, &slow)) {
        return -1;
    }
    if (!PyType_IsSubtype((PyTypeObject *)decision_type, &PyTuple_Type)
        || !PyType_IsSubtype((PyTypeObject *)command_type, &PyTuple_Type)) {
        PyErr_SetString(PyExc_TypeError, "Decision and Command must be tuple types");
        return -1;
    }
    if (!tuple_of(names, DG_N_STATES, "names") || !tuple_of(levels, DG_N_STATES, "levels")
        || !tuple_of(modes, DG_N_STATES, "modes") || !tuple_of(labels, -1, "labels")
        || !tuple_of(edits, DG_N_EDITS, "edits") || !tuple_of(reasons, DG_N_STATES, "reasons")
        || !tuple_of(signals, DG_N_SIGNALS, "signals")) {
        return -1;
    }
    for (i = 0; i < DG_N_STATES; ++i) {
        if (!tuple_of(PyTuple_GET_ITEM(reasons, i), DG_N_SYMBOLS, "reasons[state]")) {
            return -1;
        }
    }
    if (!PyCallable_Check(slow) || (audit != Py_None && !PyCallable_Check(audit))) {
        PyErr_SetString(PyExc_TypeError, "slow and audit must be callables");
        return -1;
    }
    Py_INCREF(decision_type);
    Py_INCREF(command_type);
    Py_INCREF(names);
    Py_INCREF(levels);
    Py_INCREF(modes);
    Py_INCREF(labels);
    Py_INCREF(edits);
    Py_INCREF(reasons);
    Py_INCREF(signals);
    Py_INCREF(audit);
    Py_INCREF(slow);
    self->decision_type = (PyTypeObject *)decision_type;
    self->command_type = (PyTypeObject *)command_type;
    self->names = names;
    self->levels = levels;
    self->modes = modes;
    self->labels = labels;
    self->edits = edits;
    self->reasons = reasons;
    self->signals = signals;
    self->audit = audit;
    self->slow = slow;
    self->kw_escalated = Py_BuildValue("(s)", "escalated");
    if (self->kw_escalated == NULL) {
        return -1;
    }
    for (i = 0; i < 3; ++i) {
        self->human_words[i] = PyUnicode_InternFromString(words[i]);
        if (self->human_words[i] == NULL) {
            return -1;
        }
    }
    dg_init(&self->guard);
    return 0;
}

/* a tuple subclass instance (a NamedTuple) from n new references, which it steals */
static PyObject *named(PyTypeObject *type, PyObject **items, Py_ssize_t n)
{
    Py_ssize_t i;
    PyObject *obj = type->tp_alloc(type, n);
    if (obj == NULL) {
        for (i = 0; i < n; ++i) {
            Py_XDECREF(items[i]);
        }
        return NULL;
    }
    for (i = 0; i < n; ++i) {
        PyTuple_SET_ITEM(obj, i, items[i]);
    }
    return obj;
}

static int dg_finite(double x) { return x - x == 0.0; }

/* the bands of well-formed raw scores; 0 when the input needs the Python readers */
static int fast_bands(Stepper *self, PyObject *verdicts, int *band)
{
    int k;
    if (DG_N_SIGNALS == 1 && PyFloat_CheckExact(verdicts)) {
        band[0] = dg_band_of_score(0, PyFloat_AS_DOUBLE(verdicts));
        return band[0] >= 0;
    }
    if (!PyDict_CheckExact(verdicts) || PyDict_GET_SIZE(verdicts) != DG_N_SIGNALS) {
        return 0;
    }
    for (k = 0; k < DG_N_SIGNALS; ++k) {
        PyObject *v = PyDict_GetItemWithError(verdicts, PyTuple_GET_ITEM(self->signals, k));
        if (v == NULL) {
            PyErr_Clear(); /* a key whose __eq__ raises: the Python readers */
            return 0;
        }
        if (!PyFloat_CheckExact(v)) {
            return 0;
        }
        band[k] = dg_band_of_score(k, PyFloat_AS_DOUBLE(v));
        if (band[k] < 0) {
            return 0;
        }
    }
    return 1;
}

static int fast_command(Stepper *self, PyObject *command, double *out)
{
    PyObject **items;
    int i;
    if (PyTuple_CheckExact(command) || Py_TYPE(command) == self->command_type) {
        if (PyTuple_GET_SIZE(command) != 3) {
            return 0;
        }
        items = ((PyTupleObject *)command)->ob_item;
    } else if (PyList_CheckExact(command)) {
        if (PyList_GET_SIZE(command) != 3) {
            return 0;
        }
        items = ((PyListObject *)command)->ob_item;
    } else {
        return 0;
    }
    for (i = 0; i < 3; ++i) {
        if (!PyFloat_CheckExact(items[i])) {
            return 0;
        }
        out[i] = PyFloat_AS_DOUBLE(items[i]);
        if (!dg_finite(out[i])) {
            return 0;
        }
    }
    return 1;
}

static int human_code(Stepper *self, PyObject *human)
{
    int i;
    if (human == NULL) {
        return 0;
    }
    if (!PyUnicode_CheckExact(human)) {
        return -1;
    }
    for (i = 0; i < 3; ++i) { /* interned literals are the usual case */
        if (human == self->human_words[i]) {
            return i;
        }
    }
    for (i = 0; i < 3; ++i) {
        int same = PyUnicode_Compare(human, self->human_words[i]);
        if (same == 0) {
            return i;
        }
        if (same == -1 && PyErr_Occurred()) {
            PyErr_Clear();
            return -1;
        }
    }
    return -1;
}

/* the Python readers: band codes, command, speed of the zone, human code and note */
static int slow_inputs(Stepper *self, PyObject *const *argv, int *band, double *cmd,
                       double *speed, int *human, PyObject **note)
{
    PyObject *got, *codes;
    int k;
    PyObject *args[4] = {argv[0], argv[1], argv[2], argv[3] ? argv[3] : self->human_words[0]};
    got = PyObject_Vectorcall(self->slow, args, 4, NULL);
    if (got == NULL) {
        return 0;
    }
    if (!PyTuple_CheckExact(got) || PyTuple_GET_SIZE(got) != 7) {
        Py_DECREF(got);
        PyErr_SetString(PyExc_SystemError, "the slow reader must return a 7-tuple");
        return 0;
    }
    codes = PyTuple_GET_ITEM(got, 0);
    if (!PyTuple_CheckExact(codes) || PyTuple_GET_SIZE(codes) != DG_N_SIGNALS) {
        Py_DECREF(got);
        PyErr_SetString(PyExc_SystemError, "the slow reader returned bad band codes");
        return 0;
    }
    for (k = 0; k < DG_N_SIGNALS; ++k) {
        band[k] = (int)PyLong_AsLong(PyTuple_GET_ITEM(codes, k));
    }
    cmd[0] = PyFloat_AsDouble(PyTuple_GET_ITEM(got, 1));
    cmd[1] = PyFloat_AsDouble(PyTuple_GET_ITEM(got, 2));
    cmd[2] = PyFloat_AsDouble(PyTuple_GET_ITEM(got, 3));
    *speed = PyFloat_AsDouble(PyTuple_GET_ITEM(got, 4));
    *human = (int)PyLong_AsLong(PyTuple_GET_ITEM(got, 5));
    *note = PyTuple_GET_ITEM(got, 6);
    Py_INCREF(*note);
    Py_DECREF(got);
    if (PyErr_Occurred()) {
        Py_CLEAR(*note);
        return 0;
    }
    return 1;
}

static const char *const arg_names[4] = {"verdicts", "command", "speed", "human"};

static int bind_args(PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames, PyObject **argv)
{
    Py_ssize_t i, nkw = kwnames ? PyTuple_GET_SIZE(kwnames) : 0;
    int j;
    if (nargs > 4) {
        PyErr_Format(PyExc_TypeError, "step() takes at most 4 arguments (%zd given)", nargs);
        return 0;
    }
    for (j = 0; j < 4; ++j) {
        argv[j] = j < nargs ? args[j] : NULL;
    }
    for (i = 0; i < nkw; ++i) {
        PyObject *key = PyTuple_GET_ITEM(kwnames, i);
        for (j = 0; j < 4; ++j) {
            if (PyUnicode_CompareWithASCIIString(key, arg_names[j]) == 0) {
                break;
            }
        }
        if (j == 4 || argv[j] != NULL) {
            PyErr_Format(PyExc_TypeError, "step() got %s keyword argument '%U'",
                         j == 4 ? "an unexpected" : "a repeated", key);
            return 0;
        }
        argv[j] = args[nargs + i];
    }
    for (j = 0; j < 3; ++j) {
        if (argv[j] == NULL) {
            PyErr_Format(PyExc_TypeError, "step() missing required argument '%s'", arg_names[j]);
            return 0;
        }
    }
    return 1;
}

static PyObject *Stepper_step(Stepper *self, PyObject *const *args, Py_ssize_t nargs,
                              PyObject *kwnames)
{
    PyObject *argv[4];
    int band[DG_N_SIGNALS];
    double cmd[3], speed;
    int human;
    PyObject *note = NULL;
    uint16_t previous;
    dg_decision d;
    PyObject *items[10], *reason, *decision;
    int noted;
    if (!bind_args(args, nargs, kwnames, argv)) {
        return NULL;
    }
    human = human_code(self, argv[3]);
    speed = PyFloat_CheckExact(argv[2]) ? PyFloat_AS_DOUBLE(argv[2]) : -1.0;
    if (human < 0 || !(speed >= 0.0 && dg_finite(speed)) || !fast_command(self, argv[1], cmd)
        || !fast_bands(self, argv[0], band)) {
        if (!slow_inputs(self, argv, band, cmd, &speed, &human, &note)) {
            return NULL;
        }
    }
    previous = self->guard.state;
    dg_step(&self->guard, band, speed, human, cmd[0], cmd[1], cmd[2], &d);
    noted = note != NULL && PyUnicode_GET_LENGTH(note) > 0;
    reason = PyTuple_GET_ITEM(PyTuple_GET_ITEM(self->reasons, previous), d.symbol);
    if (noted) {
        reason = PyUnicode_FromFormat("%U [%U]", reason, note);
        if (reason == NULL) {
            Py_DECREF(note);
            return NULL;
        }
    } else {
        Py_INCREF(reason);
    }
    Py_XDECREF(note);
    items[0] = PyFloat_FromDouble(d.steer);
    items[1] = PyFloat_FromDouble(d.throttle);
    items[2] = PyFloat_FromDouble(d.brake);
    if (items[0] == NULL || items[1] == NULL || items[2] == NULL) {
        Py_XDECREF(items[0]);
        Py_XDECREF(items[1]);
        Py_XDECREF(items[2]);
        Py_DECREF(reason);
        return NULL;
    }
    items[6] = named(self->command_type, items, 3);
    if (items[6] == NULL) {
        Py_DECREF(reason);
        return NULL;
    }
    items[0] = PyLong_FromUnsignedLong(d.step);
    if (items[0] == NULL) {
        Py_DECREF(items[6]);
        Py_DECREF(reason);
        return NULL;
    }
    items[1] = PyTuple_GET_ITEM(self->names, d.state);
    items[2] = PyTuple_GET_ITEM(self->levels, d.state);
    items[3] = PyTuple_GET_ITEM(self->modes, d.state);
    items[4] = PyTuple_GET_ITEM(self->labels, d.values);
    items[5] = noted ? Py_True : Py_False;
    items[7] = PyTuple_GET_ITEM(self->edits, d.edit);
    items[8] = d.intervened ? Py_True : Py_False;
    items[9] = reason;
    Py_INCREF(items[1]);
    Py_INCREF(items[2]);
    Py_INCREF(items[3]);
    Py_INCREF(items[4]);
    Py_INCREF(items[5]);
    Py_INCREF(items[7]);
    Py_INCREF(items[8]);
    decision = named(self->decision_type, items, 10);
    if (decision == NULL) {
        return NULL;
    }
    if ((d.intervened || noted || d.state != previous) && self->audit != Py_None) {
        PyObject *call[2], *done;
        int escalated = PyObject_RichCompareBool(PyTuple_GET_ITEM(self->levels, d.state),
                                                 PyTuple_GET_ITEM(self->levels, previous),
                                                 Py_GT);
        call[0] = decision;
        call[1] = escalated > 0 ? Py_True : Py_False;
        done = PyObject_Vectorcall(self->audit, call, 1, self->kw_escalated);
        if (done == NULL) {
            PyErr_Clear(); /* a custom audit object that raises: counted, never raised */
            self->audit_errors += 1;
        } else {
            Py_DECREF(done);
        }
    }
    return decision;
}

static PyObject *Stepper_reset(Stepper *self, PyObject *unused)
{
    (void)unused;
    dg_init(&self->guard);
    Py_RETURN_NONE;
}

static PyObject *Stepper_set_audit(Stepper *self, PyObject *audit)
{
    if (audit != Py_None && !PyCallable_Check(audit)) {
        PyErr_SetString(PyExc_TypeError, "audit must be a callable or None");
        return NULL;
    }
    Py_INCREF(audit);
    Py_SETREF(self->audit, audit);
    Py_RETURN_NONE;
}

static PyObject *Stepper_get_state(Stepper *self, void *closure)
{
    (void)closure;
    return PyLong_FromLong(self->guard.state);
}

static PyObject *Stepper_get_steps(Stepper *self, void *closure)
{
    (void)closure;
    return PyLong_FromUnsignedLong(self->guard.step);
}

static PyObject *Stepper_get_audit_errors(Stepper *self, void *closure)
{
    (void)closure;
    return PyLong_FromSsize_t(self->audit_errors);
}

static int Stepper_set_audit_errors(Stepper *self, PyObject *value, void *closure)
{
    Py_ssize_t n;
    (void)closure;
    if (value == NULL) {
        PyErr_SetString(PyExc_TypeError, "audit_errors cannot be deleted");
        return -1;
    }
    n = PyLong_AsSsize_t(value);
    if (n == -1 && PyErr_Occurred()) {
        return -1;
    }
    self->audit_errors = n;
    return 0;
}

static PyMethodDef Stepper_methods[] = {
    {"step", (PyCFunction)(void (*)(void))Stepper_step, METH_FASTCALL | METH_KEYWORDS,
     "step(verdicts, command, speed, human='none') -> Decision"},
    {"reset", (PyCFunction)Stepper_reset, METH_NOARGS, "back to the initial state, step 0"},
    {"set_audit", (PyCFunction)Stepper_set_audit, METH_O, "the audit callable (or None)"},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef Stepper_getset[] = {
    {"state", (getter)Stepper_get_state, NULL, "the state's index", NULL},
    {"steps", (getter)Stepper_get_steps, NULL, "steps since the last reset", NULL},
    {"audit_errors", (getter)Stepper_get_audit_errors, (setter)Stepper_set_audit_errors,
     "exceptions raised by the audit callable", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject StepperType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "{module}.Stepper",
    .tp_basicsize = sizeof(Stepper),
    .tp_dealloc = (destructor)Stepper_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "the generated C enforcer stepped from Python",
    .tp_methods = Stepper_methods,
    .tp_getset = Stepper_getset,
    .tp_init = (initproc)Stepper_init,
    .tp_new = PyType_GenericNew,
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "{module}", "DeepGuard's generated enforcer", -1, NULL,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit_{module}(void)
{
    PyObject *m;
    if (PyType_Ready(&StepperType) < 0) {
        return NULL;
    }
    m = PyModule_Create(&module_def);
    if (m == NULL) {
        return NULL;
    }
    Py_INCREF(&StepperType);
    if (PyModule_AddObject(m, "Stepper", (PyObject *)&StepperType) < 0) {
        Py_DECREF(&StepperType);
        Py_DECREF(m);
        return NULL;
    }
    if (PyModule_AddStringConstant(m, "AUTOMATON_SHA256", DG_AUTOMATON_SHA256) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
"""
