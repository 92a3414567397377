// The C++ instance behind a boost.python-wrapped Pinocchio object (Model, Data,
// GeometryModel, GeometryData, SE3), for the robots layer's nanobind module.
// boost.python's registry lives in libboost_python, shared with Pinocchio's own
// module, so the instance found is the very one the Python side holds.
#pragma once

#include <boost/python.hpp>
#include <nanobind/nanobind.h>

#include <string>

namespace hqp_robots {

// The C++ object behind `obj`, or a TypeError naming `what`.
template <class T>
T& unwrap(nanobind::handle obj, const char* what) {
  namespace bp = boost::python;
  void* p = bp::converter::get_lvalue_from_python(obj.ptr(),
                                                  bp::converter::registered<T>::converters);
  if (p == nullptr) {
    PyErr_Clear();  // boost.python may leave its own error set
    throw nanobind::type_error(
        (std::string(what) + " must be a " + what + " of the installed pin").c_str());
  }
  return *static_cast<T*>(p);
}

// Register frame_rows (src/cpp/robots/frames.cpp) and joint_bounds
// (src/cpp/robots/limits.cpp) in the module.
void register_frames(nanobind::module_& m);
void register_limits(nanobind::module_& m);

}  // namespace hqp_robots
