// A read-only array input of the robots layer's nanobind module, viewed through
// hqp::Buffer (the library's read-only arrays then cost no failed DLPack export).
#pragma once

#include <nanobind/nanobind.h>

#include <cstddef>
#include <string>

#include "buffer.hpp"

namespace hqp_robots {

// A native T array: 1-D (Cols 0) or (N, Cols), any whole-element strides unless
// `c_order` asks for C order; anything else is a TypeError naming `what`.
template <class T, int Cols = 0>
class Input {
 public:
  Input(nanobind::handle obj, const char* what, bool c_order) {
    if (!buffer_.get<T>(obj.ptr(), Cols ? 2 : 1) || (c_order && !buffer_.c_contiguous()) ||
        (Cols && buffer_.shape(1) != Cols)) {
      throw nanobind::type_error((std::string(what) + ": expected a " +
                                  (c_order ? "C-contiguous " : "") + (Cols ? "(N, 3)" : "1-D") +
                                  " array of the right dtype")
                                     .c_str());
    }
  }
  std::size_t size() const { return std::size_t(buffer_.shape(0)); }
  T operator()(std::size_t i) const { return buffer_.data<T>()[Eigen::Index(i) * buffer_.stride(0)]; }
  T operator()(std::size_t i, std::size_t j) const {
    return buffer_.data<T>()[Eigen::Index(i) * buffer_.stride(0) + Eigen::Index(j) * buffer_.stride(1)];
  }

 private:
  hqp::Buffer buffer_;
};

}  // namespace hqp_robots
