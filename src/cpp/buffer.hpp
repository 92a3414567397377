// An array read through the buffer protocol, for the nanobind modules' inputs.
//
// numpy's buffer export costs a fraction of nanobind's ndarray import, which
// goes through DLPack and, for a read-only array (a RobotState's q, a Solution's
// partial solutions, the constant rows the library keeps read-only), first
// asks for an export numpy refuses, raising and clearing an exception. Only
// native float64, int64 and bool arrays are read so; anything else is the
// caller's to convert. The view is released with the GIL held, when the
// Buffer goes out of scope (at the end of the call).
#pragma once

#include <Python.h>

#include <Eigen/Core>
#include <cstdint>
#include <type_traits>

namespace hqp {

class Buffer {
 public:
  Buffer() = default;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  ~Buffer() { release(); }

  // Whether obj is a native T buffer (T: double, std::int64_t or bool) of ndim
  // dimensions with whole-element strides.
  template <class T>
  bool get(PyObject* obj, int ndim) {
    release();
    if (!PyObject_CheckBuffer(obj)) return false;
    if (PyObject_GetBuffer(obj, &view_, PyBUF_RECORDS_RO) != 0) {
      PyErr_Clear();
      return false;
    }
    held_ = true;
    if (!has_format<T>() || view_.ndim != ndim) return false;
    for (int i = 0; i < ndim; ++i) {
      if (view_.strides[i] % Py_ssize_t(sizeof(T)) != 0) return false;
    }
    return true;
  }

  template <class T = double>
  const T* data() const {
    return static_cast<const T*>(view_.buf);
  }
  Eigen::Index shape(int i) const { return Eigen::Index(view_.shape[i]); }
  // In elements.
  Eigen::Index stride(int i) const { return Eigen::Index(view_.strides[i] / view_.itemsize); }
  // C order (the stride of a dimension of extent 1 does not matter, as for numpy).
  bool c_contiguous() const {
    Eigen::Index expected = 1;
    for (int i = view_.ndim - 1; i >= 0; --i) {
      if (shape(i) > 1 && stride(i) != expected) return false;
      expected *= shape(i);
    }
    return true;
  }

 private:
  void release() {
    if (held_) PyBuffer_Release(&view_);
    held_ = false;
  }
  // The struct-module format of a native T: "d", "q" or "l" (8 bytes), "?"; a
  // leading byte-order mark of native order ('@', '=', '<' on this little-endian
  // ABI) is accepted.
  template <class T>
  bool has_format() const {
    const char* f = view_.format;
    if (f == nullptr || view_.itemsize != Py_ssize_t(sizeof(T))) return false;
    if (f[0] == '@' || f[0] == '=' || f[0] == '<') ++f;
    if (f[0] == 0 || f[1] != 0) return false;
    if constexpr (std::is_same_v<T, double>) return f[0] == 'd';
    if constexpr (std::is_same_v<T, std::int64_t>) return f[0] == 'q' || f[0] == 'l';
    if constexpr (std::is_same_v<T, bool>) return f[0] == '?';
    return false;
  }

  Py_buffer view_{};
  bool held_ = false;
};

}  // namespace hqp
