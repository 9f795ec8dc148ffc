// PlanManeuver responses and BaseWrenchProfile messages from C to Python, the samples built in bulk.
//
// rclpy turns a received response into Python objects with the converter that rosidl generates
// (peakforce_interfaces__srv__plan_maneuver__response__convert_to_py). For each sample of a plan it
// imports the sample's module, calls the generated constructor (which first builds a default for
// every field: four arrays and a Duration for a JointTrajectoryPoint, two Vector3 for a Wrench) and
// then sets every field through its Python property: about 6.5 ms of a Python client's CPU for the
// paper maneuver's 502 trajectory points, 502 wrenches and 502 durations, most of its round trip's
// work after the planner.
//
// response_to_py gives the same objects, of the same classes and with the same values, in about a
// fifth of that: the generated converter builds everything but the three sample sequences (from a
// copy of the message header whose sequences say they are empty; it only reads the message), and
// the samples are made here as peakforce_ros.ros.messages builds them in the planner: each object
// by its class's __new__ with its field slots set directly, each point's arrays sliced from one
// array.array that holds all of the plan's joint values. profile_to_py does the same for a
// BaseWrenchProfile on its own (~/base_wrench_profile, the checker's measured profile). Installed by
// response_conversion.py.

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <string.h>

#include "builtin_interfaces/msg/detail/duration__functions.h"
#include "geometry_msgs/msg/detail/wrench__functions.h"
#include "peakforce_interfaces/srv/detail/plan_maneuver__struct.h"
#include "rosidl_runtime_c/primitives_sequence_functions.h"
#include "trajectory_msgs/msg/detail/joint_trajectory_point__functions.h"

typedef PyObject * (* convert_to_py_function)(void *);
typedef bool (* convert_from_py_function)(PyObject *, void *);

static convert_to_py_function generated_to_py = NULL;
static PyObject * point_class = NULL;
static PyObject * duration_class = NULL;
static PyObject * wrench_class = NULL;
static PyObject * vector3_class = NULL;
static PyObject * array_class = NULL;
static PyObject * trajectory_class = NULL;
static PyObject * profile_class = NULL;
static PyObject * response_class = NULL;
static PyObject * no_arguments = NULL;

enum {
  NAME_CHECK_FIELDS, NAME_POSITIONS, NAME_VELOCITIES, NAME_ACCELERATIONS, NAME_EFFORT,
  NAME_TIME_FROM_START, NAME_SEC, NAME_NANOSEC, NAME_FORCE, NAME_TORQUE, NAME_X, NAME_Y, NAME_Z,
  NAME_POINTS, NAME_WRENCH, NAME_TIMES, NAME_TRAJECTORY, NAME_BASE_WRENCH,
  SLOT_POINTS, SLOT_WRENCH, SLOT_TRAJECTORY, SLOT_BASE_WRENCH, NAME_SLOTS, NAME_COUNT
};
static const char * const name_texts[NAME_COUNT] = {
  "_check_fields", "_positions", "_velocities", "_accelerations", "_effort",
  "_time_from_start", "_sec", "_nanosec", "_force", "_torque", "_x", "_y", "_z",
  "points", "wrench", "time_from_start", "trajectory", "base_wrench",
  "_points", "_wrench", "_trajectory", "_base_wrench", "__slots__",
};
static PyObject * names[NAME_COUNT];

// A new instance of a generated message class without its constructor (cls.__new__(cls)), field
// checks off (what the generated constructor sets unless ROS_PYTHON_CHECK_FIELDS is "1", in which
// case response_conversion.py does not install this converter).
static PyObject * bare(PyObject * cls)
{
  PyTypeObject * type = (PyTypeObject *)cls;
  PyObject * object = type->tp_new(type, no_arguments, NULL);
  if (object && PyObject_SetAttr(object, names[NAME_CHECK_FIELDS], Py_False) < 0) {
    Py_DECREF(object);
    return NULL;
  }
  return object;
}

// Set attribute `name` of `object` to `value` and release `value` (a new reference, or NULL after an error).
static int set_new(PyObject * object, int name, PyObject * value)
{
  if (!value) {
    return -1;
  }
  int rc = PyObject_SetAttr(object, names[name], value);
  Py_DECREF(value);
  return rc;
}

static PyObject * duration_to_py(const builtin_interfaces__msg__Duration * duration)
{
  PyObject * object = bare(duration_class);
  if (!object) {
    return NULL;
  }
  if (set_new(object, NAME_SEC, PyLong_FromLong(duration->sec)) < 0 ||
    set_new(object, NAME_NANOSEC, PyLong_FromUnsignedLong(duration->nanosec)) < 0)
  {
    Py_DECREF(object);
    return NULL;
  }
  return object;
}

static PyObject * vector3_to_py(const geometry_msgs__msg__Vector3 * vector)
{
  PyObject * object = bare(vector3_class);
  if (!object) {
    return NULL;
  }
  if (set_new(object, NAME_X, PyFloat_FromDouble(vector->x)) < 0 ||
    set_new(object, NAME_Y, PyFloat_FromDouble(vector->y)) < 0 ||
    set_new(object, NAME_Z, PyFloat_FromDouble(vector->z)) < 0)
  {
    Py_DECREF(object);
    return NULL;
  }
  return object;
}

static PyObject * durations_to_py(const builtin_interfaces__msg__Duration__Sequence * durations)
{
  PyObject * list = PyList_New((Py_ssize_t)durations->size);
  if (!list) {
    return NULL;
  }
  for (size_t i = 0; i < durations->size; ++i) {
    PyObject * item = duration_to_py(&durations->data[i]);
    if (!item) {
      Py_DECREF(list);
      return NULL;
    }
    PyList_SET_ITEM(list, (Py_ssize_t)i, item);
  }
  return list;
}

static PyObject * wrenches_to_py(const geometry_msgs__msg__Wrench__Sequence * wrenches)
{
  PyObject * list = PyList_New((Py_ssize_t)wrenches->size);
  if (!list) {
    return NULL;
  }
  for (size_t i = 0; i < wrenches->size; ++i) {
    PyObject * item = bare(wrench_class);
    if (!item) {
      Py_DECREF(list);
      return NULL;
    }
    PyList_SET_ITEM(list, (Py_ssize_t)i, item);
    if (set_new(item, NAME_FORCE, vector3_to_py(&wrenches->data[i].force)) < 0 ||
      set_new(item, NAME_TORQUE, vector3_to_py(&wrenches->data[i].torque)) < 0)
    {
      Py_DECREF(list);
      return NULL;
    }
  }
  return list;
}

static PyObject * points_to_py(const trajectory_msgs__msg__JointTrajectoryPoint__Sequence * points)
{
  // every point's positions, velocities, accelerations and efforts, one after the other, in one array
  size_t total = 0;
  for (size_t i = 0; i < points->size; ++i) {
    const trajectory_msgs__msg__JointTrajectoryPoint * point = &points->data[i];
    total += point->positions.size + point->velocities.size + point->accelerations.size + point->effort.size;
  }
  PyObject * bytes = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)(total * sizeof(double)));
  if (!bytes) {
    return NULL;
  }
  char * out = PyBytes_AS_STRING(bytes);
  for (size_t i = 0; i < points->size; ++i) {
    const trajectory_msgs__msg__JointTrajectoryPoint * point = &points->data[i];
    const rosidl_runtime_c__double__Sequence * parts[4] = {
      &point->positions, &point->velocities, &point->accelerations, &point->effort};
    for (int part = 0; part < 4; ++part) {
      if (parts[part]->size) {
        memcpy(out, parts[part]->data, parts[part]->size * sizeof(double));
        out += parts[part]->size * sizeof(double);
      }
    }
  }
  PyObject * values = PyObject_CallFunction(array_class, "sO", "d", bytes);  // array('d', bytes): frombytes
  Py_DECREF(bytes);
  if (!values) {
    return NULL;
  }
  PyObject * list = PyList_New((Py_ssize_t)points->size);
  if (!list) {
    Py_DECREF(values);
    return NULL;
  }
  static const int part_names[4] = {NAME_POSITIONS, NAME_VELOCITIES, NAME_ACCELERATIONS, NAME_EFFORT};
  Py_ssize_t offset = 0;
  for (size_t i = 0; i < points->size; ++i) {
    const trajectory_msgs__msg__JointTrajectoryPoint * point = &points->data[i];
    PyObject * item = bare(point_class);
    if (!item) {
      goto fail;
    }
    PyList_SET_ITEM(list, (Py_ssize_t)i, item);
    const size_t sizes[4] = {
      point->positions.size, point->velocities.size, point->accelerations.size, point->effort.size};
    for (int part = 0; part < 4; ++part) {
      Py_ssize_t end = offset + (Py_ssize_t)sizes[part];
      if (set_new(item, part_names[part], PySequence_GetSlice(values, offset, end)) < 0) {
        goto fail;
      }
      offset = end;
    }
    if (set_new(item, NAME_TIME_FROM_START, duration_to_py(&point->time_from_start)) < 0) {
      goto fail;
    }
  }
  Py_DECREF(values);
  return list;
fail:
  Py_DECREF(values);
  Py_DECREF(list);
  return NULL;
}

// Set field `field` of the message that is attribute `owner` of `response` to `value` (a new reference or NULL).
static int set_field_of(PyObject * response, int owner, int field, PyObject * value)
{
  if (!value) {
    return -1;
  }
  PyObject * message = PyObject_GetAttr(response, names[owner]);
  if (!message) {
    Py_DECREF(value);
    return -1;
  }
  int rc = PyObject_SetAttr(message, names[field], value);
  Py_DECREF(value);
  Py_DECREF(message);
  return rc;
}

static convert_to_py_function generated_profile_to_py = NULL;

static PyObject * profile_to_py(void * raw_message)
{
  const peakforce_interfaces__msg__BaseWrenchProfile * message = raw_message;
  peakforce_interfaces__msg__BaseWrenchProfile light = *message;  // shares the data, only read
  light.time_from_start.size = 0;
  light.wrench.size = 0;
  PyObject * profile = generated_profile_to_py(&light);
  if (!profile) {
    return NULL;
  }
  if (set_new(profile, NAME_TIMES, durations_to_py(&message->time_from_start)) < 0 ||
    set_new(profile, NAME_WRENCH, wrenches_to_py(&message->wrench)) < 0)
  {
    Py_DECREF(profile);
    return NULL;
  }
  return profile;
}

static PyObject * response_to_py(void * raw_message)
{
  const peakforce_interfaces__srv__PlanManeuver_Response * message = raw_message;
  peakforce_interfaces__srv__PlanManeuver_Response light = *message;  // shares the data, only read
  light.trajectory.points.size = 0;
  light.base_wrench.time_from_start.size = 0;
  light.base_wrench.wrench.size = 0;
  PyObject * response = generated_to_py(&light);
  if (!response) {
    return NULL;
  }
  if (set_field_of(response, NAME_TRAJECTORY, NAME_POINTS, points_to_py(&message->trajectory.points)) < 0 ||
    set_field_of(response, NAME_BASE_WRENCH, NAME_TIMES, durations_to_py(&message->base_wrench.time_from_start)) < 0 ||
    set_field_of(response, NAME_BASE_WRENCH, NAME_WRENCH, wrenches_to_py(&message->base_wrench.wrench)) < 0)
  {
    Py_DECREF(response);
    return NULL;
  }
  return response;
}

static PyObject * class_of(const char * module_name, const char * class_name)
{
  PyObject * module = PyImport_ImportModule(module_name);
  if (!module) {
    return NULL;
  }
  PyObject * cls = PyObject_GetAttrString(module, class_name);
  Py_DECREF(module);
  return cls;
}

// ---------------------------------------------------------------------------------------- Python to C
//
// response_from_py writes the response's C message as the generated converter does, reading the
// samples' slots directly: the generated converter (which reads every field through its Python property
// and checks each object's class name) writes a copy of the response that carries no samples, then the
// three sample sequences are filled here. Samples of other classes or field types (a list where the
// generated classes keep an array.array, an int where they keep a float) leave the whole response to
// the generated converter, before anything is written.

static convert_from_py_function generated_from_py = NULL;

// Attribute `name` of `object` (a new reference), or NULL with no exception set when it is not there.
static PyObject * slot(PyObject * object, int name)
{
  PyObject * value = PyObject_GetAttr(object, names[name]);
  if (!value) {
    PyErr_Clear();
  }
  return value;
}

// Whether `object` is an array.array of C doubles (what the generated classes keep for float64[]).
static int is_double_array(PyObject * object)
{
  if (!object || (PyObject *)Py_TYPE(object) != array_class) {
    return 0;
  }
  Py_buffer view;
  if (PyObject_GetBuffer(object, &view, PyBUF_FORMAT | PyBUF_C_CONTIGUOUS) < 0) {
    PyErr_Clear();
    return 0;
  }
  int ok = view.itemsize == sizeof(double) && view.format && strcmp(view.format, "d") == 0;
  PyBuffer_Release(&view);
  return ok;
}

static int is_duration(PyObject * object)
{
  if (!object || (PyObject *)Py_TYPE(object) != duration_class) {
    return 0;
  }
  PyObject * sec = slot(object, NAME_SEC);
  PyObject * nanosec = slot(object, NAME_NANOSEC);
  int ok = sec && nanosec && PyLong_CheckExact(sec) && PyLong_CheckExact(nanosec);
  Py_XDECREF(sec);
  Py_XDECREF(nanosec);
  return ok;
}

static int is_vector3(PyObject * object)
{
  if (!object || (PyObject *)Py_TYPE(object) != vector3_class) {
    return 0;
  }
  int ok = 1;
  for (int name = NAME_X; name <= NAME_Z && ok; ++name) {
    PyObject * value = slot(object, name);
    ok = value && PyFloat_CheckExact(value);
    Py_XDECREF(value);
  }
  return ok;
}

// Whether every sample of `points`, `times` and `wrenches` (lists) has the generated classes' layout.
static int samples_are_plain(PyObject * points, PyObject * times, PyObject * wrenches)
{
  static const int parts[4] = {NAME_POSITIONS, NAME_VELOCITIES, NAME_ACCELERATIONS, NAME_EFFORT};
  for (Py_ssize_t i = 0; i < PyList_GET_SIZE(points); ++i) {
    PyObject * point = PyList_GET_ITEM(points, i);
    if ((PyObject *)Py_TYPE(point) != point_class) {
      return 0;
    }
    for (int part = 0; part < 4; ++part) {
      PyObject * values = slot(point, parts[part]);
      int ok = is_double_array(values);
      Py_XDECREF(values);
      if (!ok) {
        return 0;
      }
    }
    PyObject * time = slot(point, NAME_TIME_FROM_START);
    int ok = is_duration(time);
    Py_XDECREF(time);
    if (!ok) {
      return 0;
    }
  }
  for (Py_ssize_t i = 0; i < PyList_GET_SIZE(times); ++i) {
    if (!is_duration(PyList_GET_ITEM(times, i))) {
      return 0;
    }
  }
  for (Py_ssize_t i = 0; i < PyList_GET_SIZE(wrenches); ++i) {
    PyObject * wrench = PyList_GET_ITEM(wrenches, i);
    if ((PyObject *)Py_TYPE(wrench) != wrench_class) {
      return 0;
    }
    PyObject * force = slot(wrench, NAME_FORCE);
    PyObject * torque = slot(wrench, NAME_TORQUE);
    int ok = is_vector3(force) && is_vector3(torque);
    Py_XDECREF(force);
    Py_XDECREF(torque);
    if (!ok) {
      return 0;
    }
  }
  return 1;
}

// A copy of `object` (a generated message) by its class's __new__, every slot that is set copied (the
// same objects), but slot `replaced` set to `value` (borrowed; -1: none).
static PyObject * slot_copy(PyObject * object, int replaced, PyObject * value)
{
  PyObject * cls = (PyObject *)Py_TYPE(object);
  PyObject * slots = PyObject_GetAttr(cls, names[NAME_SLOTS]);
  if (!slots) {
    return NULL;
  }
  PyObject * sequence = PySequence_Fast(slots, "__slots__ of a generated message");
  Py_DECREF(slots);
  if (!sequence) {
    return NULL;
  }
  PyTypeObject * type = (PyTypeObject *)cls;
  PyObject * copy = type->tp_new(type, no_arguments, NULL);
  for (Py_ssize_t i = 0; copy && i < PySequence_Fast_GET_SIZE(sequence); ++i) {
    PyObject * name = PySequence_Fast_GET_ITEM(sequence, i);
    PyObject * item;
    if (replaced >= 0 && PyUnicode_Compare(name, names[replaced]) == 0) {
      Py_INCREF(value);
      item = value;
    } else {
      item = PyObject_GetAttr(object, name);
      if (!item) {
        PyErr_Clear();  // a slot that is not set stays unset
        continue;
      }
    }
    if (PyObject_SetAttr(copy, name, item) < 0) {
      Py_CLEAR(copy);
    }
    Py_DECREF(item);
  }
  Py_DECREF(sequence);
  return copy;
}

// `response` with trajectory.points, base_wrench.time_from_start and base_wrench.wrench empty (new objects
// for the response, its trajectory and its profile; every other field the same object).
static PyObject * without_samples(PyObject * response, PyObject * trajectory, PyObject * profile)
{
  PyObject * empty = PyList_New(0);
  if (!empty) {
    return NULL;
  }
  PyObject * light_trajectory = slot_copy(trajectory, SLOT_POINTS, empty);
  PyObject * light_profile = slot_copy(profile, SLOT_WRENCH, empty);
  PyObject * light = NULL;
  if (light_profile) {
    PyObject * other = PyList_New(0);  // a list of its own for the times (the generated classes never share one)
    if (other && PyObject_SetAttr(light_profile, names[NAME_TIMES], other) < 0) {
      Py_CLEAR(light_profile);
    }
    Py_XDECREF(other);
  }
  if (light_trajectory && light_profile) {
    light = slot_copy(response, SLOT_TRAJECTORY, light_trajectory);
    if (light && PyObject_SetAttr(light, names[SLOT_BASE_WRENCH], light_profile) < 0) {
      Py_CLEAR(light);
    }
  }
  Py_DECREF(empty);
  Py_XDECREF(light_trajectory);
  Py_XDECREF(light_profile);
  return light;
}

static void duration_from_py(PyObject * object, builtin_interfaces__msg__Duration * duration)
{
  PyObject * sec = slot(object, NAME_SEC);
  PyObject * nanosec = slot(object, NAME_NANOSEC);
  duration->sec = (int32_t)PyLong_AsLong(sec);
  duration->nanosec = (uint32_t)PyLong_AsUnsignedLong(nanosec);
  Py_DECREF(sec);
  Py_DECREF(nanosec);
}

static void vector3_from_py(PyObject * object, geometry_msgs__msg__Vector3 * vector)
{
  double * values[3] = {&vector->x, &vector->y, &vector->z};
  for (int name = NAME_X; name <= NAME_Z; ++name) {
    PyObject * value = slot(object, name);
    *values[name - NAME_X] = PyFloat_AS_DOUBLE(value);
    Py_DECREF(value);
  }
}

static bool fill_samples(PyObject * points, PyObject * times, PyObject * wrenches,
  peakforce_interfaces__srv__PlanManeuver_Response * message)
{
  static const int parts[4] = {NAME_POSITIONS, NAME_VELOCITIES, NAME_ACCELERATIONS, NAME_EFFORT};
  trajectory_msgs__msg__JointTrajectoryPoint__Sequence * point_sequence = &message->trajectory.points;
  trajectory_msgs__msg__JointTrajectoryPoint__Sequence__fini(point_sequence);
  if (!trajectory_msgs__msg__JointTrajectoryPoint__Sequence__init(point_sequence, (size_t)PyList_GET_SIZE(points))) {
    PyErr_SetString(PyExc_RuntimeError, "unable to create the trajectory's points");
    return false;
  }
  for (Py_ssize_t i = 0; i < PyList_GET_SIZE(points); ++i) {
    PyObject * point = PyList_GET_ITEM(points, i);
    trajectory_msgs__msg__JointTrajectoryPoint * out = &point_sequence->data[i];
    rosidl_runtime_c__double__Sequence * sequences[4] = {
      &out->positions, &out->velocities, &out->accelerations, &out->effort};
    for (int part = 0; part < 4; ++part) {
      PyObject * values = slot(point, parts[part]);
      Py_buffer view;
      if (PyObject_GetBuffer(values, &view, PyBUF_SIMPLE) < 0) {
        Py_DECREF(values);
        return false;
      }
      size_t count = (size_t)view.len / sizeof(double);
      bool ok = rosidl_runtime_c__double__Sequence__init(sequences[part], count);
      if (ok && count) {
        memcpy(sequences[part]->data, view.buf, count * sizeof(double));
      }
      PyBuffer_Release(&view);
      Py_DECREF(values);
      if (!ok) {
        PyErr_SetString(PyExc_RuntimeError, "unable to create a trajectory point's values");
        return false;
      }
    }
    PyObject * time = slot(point, NAME_TIME_FROM_START);
    duration_from_py(time, &out->time_from_start);
    Py_DECREF(time);
  }
  builtin_interfaces__msg__Duration__Sequence * time_sequence = &message->base_wrench.time_from_start;
  builtin_interfaces__msg__Duration__Sequence__fini(time_sequence);
  if (!builtin_interfaces__msg__Duration__Sequence__init(time_sequence, (size_t)PyList_GET_SIZE(times))) {
    PyErr_SetString(PyExc_RuntimeError, "unable to create the wrench profile's times");
    return false;
  }
  for (Py_ssize_t i = 0; i < PyList_GET_SIZE(times); ++i) {
    duration_from_py(PyList_GET_ITEM(times, i), &time_sequence->data[i]);
  }
  geometry_msgs__msg__Wrench__Sequence * wrench_sequence = &message->base_wrench.wrench;
  geometry_msgs__msg__Wrench__Sequence__fini(wrench_sequence);
  if (!geometry_msgs__msg__Wrench__Sequence__init(wrench_sequence, (size_t)PyList_GET_SIZE(wrenches))) {
    PyErr_SetString(PyExc_RuntimeError, "unable to create the wrench profile's wrenches");
    return false;
  }
  for (Py_ssize_t i = 0; i < PyList_GET_SIZE(wrenches); ++i) {
    PyObject * wrench = PyList_GET_ITEM(wrenches, i);
    PyObject * force = slot(wrench, NAME_FORCE);
    PyObject * torque = slot(wrench, NAME_TORQUE);
    vector3_from_py(force, &wrench_sequence->data[i].force);
    vector3_from_py(torque, &wrench_sequence->data[i].torque);
    Py_DECREF(force);
    Py_DECREF(torque);
  }
  return true;
}

static bool response_from_py(PyObject * response, void * raw_message)
{
  PyObject * trajectory = NULL, * profile = NULL, * points = NULL, * times = NULL, * wrenches = NULL;
  bool plain = (PyObject *)Py_TYPE(response) == response_class;
  if (plain) {
    trajectory = slot(response, SLOT_TRAJECTORY);
    profile = slot(response, SLOT_BASE_WRENCH);
    plain = trajectory && profile && (PyObject *)Py_TYPE(trajectory) == trajectory_class &&
      (PyObject *)Py_TYPE(profile) == profile_class;
  }
  if (plain) {
    points = slot(trajectory, SLOT_POINTS);
    times = slot(profile, NAME_TIMES);
    wrenches = slot(profile, SLOT_WRENCH);
    plain = points && times && wrenches && PyList_CheckExact(points) && PyList_CheckExact(times) &&
      PyList_CheckExact(wrenches) && samples_are_plain(points, times, wrenches);
  }
  bool ok;
  if (!plain) {
    ok = generated_from_py(response, raw_message);
  } else {
    PyObject * light = without_samples(response, trajectory, profile);
    ok = light && generated_from_py(light, raw_message) && fill_samples(points, times, wrenches, raw_message);
    Py_XDECREF(light);
  }
  Py_XDECREF(trajectory);
  Py_XDECREF(profile);
  Py_XDECREF(points);
  Py_XDECREF(times);
  Py_XDECREF(wrenches);
  return ok;
}

// The classes and attribute names the converters use, looked up once.
static int prepare(void)
{
  if (!point_class) {
    point_class = class_of("trajectory_msgs.msg", "JointTrajectoryPoint");
    duration_class = class_of("builtin_interfaces.msg", "Duration");
    wrench_class = class_of("geometry_msgs.msg", "Wrench");
    vector3_class = class_of("geometry_msgs.msg", "Vector3");
    array_class = class_of("array", "array");
    trajectory_class = class_of("trajectory_msgs.msg", "JointTrajectory");
    profile_class = class_of("peakforce_interfaces.msg._base_wrench_profile", "BaseWrenchProfile");
    response_class = class_of("peakforce_interfaces.srv._plan_maneuver", "PlanManeuver_Response");
    no_arguments = PyTuple_New(0);
    for (int i = 0; i < NAME_COUNT; ++i) {
      names[i] = PyUnicode_InternFromString(name_texts[i]);
      if (!names[i]) {
        Py_CLEAR(point_class);
        return -1;
      }
    }
    if (!point_class || !duration_class || !wrench_class || !vector3_class || !array_class || !no_arguments ||
      !trajectory_class || !profile_class || !response_class)
    {
      Py_CLEAR(point_class);
      return -1;
    }
  }
  return 0;
}

// A capsule of `converter`, named as `capsule` (the generated converter's, whose function is stored in `generated`).
static PyObject * wrapped(PyObject * capsule, convert_to_py_function * generated, convert_to_py_function converter)
{
  if (!PyCapsule_CheckExact(capsule)) {
    PyErr_SetString(PyExc_TypeError, "expected the generated converter's capsule (a metaclass's _CONVERT_TO_PY)");
    return NULL;
  }
  const char * name = PyCapsule_GetName(capsule);
  void * pointer = PyCapsule_GetPointer(capsule, name);
  if (!pointer || prepare() < 0) {
    return NULL;
  }
  if (pointer == (void *)converter) {  // already this converter: wrapping it again would make it call itself
    Py_INCREF(capsule);
    return capsule;
  }
  *generated = (convert_to_py_function)pointer;
  return PyCapsule_New((void *)converter, name, NULL);
}

static PyObject * wrap_response(PyObject * Py_UNUSED(module), PyObject * capsule)
{
  return wrapped(capsule, &generated_to_py, response_to_py);
}

static PyObject * wrap_response_from_py(PyObject * Py_UNUSED(module), PyObject * capsule)
{
  if (!PyCapsule_CheckExact(capsule)) {
    PyErr_SetString(PyExc_TypeError, "expected the generated converter's capsule (a metaclass's _CONVERT_FROM_PY)");
    return NULL;
  }
  const char * name = PyCapsule_GetName(capsule);
  void * pointer = PyCapsule_GetPointer(capsule, name);
  if (!pointer || prepare() < 0) {
    return NULL;
  }
  if (pointer == (void *)response_from_py) {  // already this converter
    Py_INCREF(capsule);
    return capsule;
  }
  generated_from_py = (convert_from_py_function)pointer;
  return PyCapsule_New((void *)response_from_py, name, NULL);
}

static PyObject * wrap_profile(PyObject * Py_UNUSED(module), PyObject * capsule)
{
  return wrapped(capsule, &generated_profile_to_py, profile_to_py);
}

static PyMethodDef methods[] = {
  {"wrap_response", wrap_response, METH_O,
    "The bulk converter of PlanManeuver responses (a capsule), from the generated converter's capsule."},
  {"wrap_response_from_py", wrap_response_from_py, METH_O,
    "The bulk converter of PlanManeuver responses from Python (a capsule), from the generated converter's capsule."},
  {"wrap_profile", wrap_profile, METH_O,
    "The bulk converter of BaseWrenchProfile messages (a capsule), from the generated converter's capsule."},
  {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_definition = {
  PyModuleDef_HEAD_INIT, "_response_conversion",
  "PlanManeuver responses from C to Python with the samples built in bulk (see response_conversion.py).",
  -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__response_conversion(void)
{
  return PyModule_Create(&module_definition);
}
