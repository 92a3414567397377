// hqp.robots._distances.joint_bounds: the velocity box of a joint limit without
// acceleration limits, and how far q is outside its range, in one call.
//
// The numpy reference is hqp.tasks.limits.JointLimit._bounds (its branch
// without acceleration limits) and JointLimit.violation; tests/test_distance_kernel.py
// holds the two equal to the last bit. Per row i (a joint velocity):
//   lo_pos = rate (lo_i - q_i), hi_pos = rate (hi_i - q_i)    (a bounded row; else -inf, +inf)
//   lower = max(lo_pos, -v_max), upper = min(hi_pos, v_max)
//   where lower > upper (q outside its range by more than v_max dt), the position
//   bound wins: lower = upper = (hi_pos < -v_max ? hi_pos : lo_pos).
#include "input.hpp"
#include "unwrap.hpp"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <algorithm>
#include <cstdint>
#include <limits>

namespace nb = nanobind;

namespace hqp_robots {
namespace {

using OutVector = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

double joint_bounds(nb::handle q_obj, nb::handle iq_obj, nb::handle lo_obj, nb::handle hi_obj,
                    nb::handle vmax_obj, double rate, OutVector lower, OutVector upper) {
  // Any strides (q is a RobotState's read-only array).
  const Input<double> q(q_obj, "joint_bounds: q (float64)", false);
  const Input<std::int64_t> iq(iq_obj, "joint_bounds: iq (int64)", false);
  const Input<double> lo(lo_obj, "joint_bounds: lo (float64)", false);
  const Input<double> hi(hi_obj, "joint_bounds: hi (float64)", false);
  const Input<double> vmax(vmax_obj, "joint_bounds: vmax (float64)", false);
  const std::size_t rows = iq.size();
  if (lo.size() != rows || hi.size() != rows || vmax.size() != rows ||
      lower.shape(0) != rows || upper.shape(0) != rows) {
    throw nb::value_error("joint_bounds: iq, lo, hi, vmax, lower and upper need one entry a row");
  }
  const std::int64_t nq = std::int64_t(q.size());
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double violation = 0.0;
  for (std::size_t i = 0; i < rows; ++i) {
    const std::int64_t k = iq(i);
    if (k >= nq) throw nb::index_error("joint_bounds: a position index is outside q");
    double lo_pos = -kInf, hi_pos = kInf;
    if (k >= 0) {
      const double x = q(std::size_t(k));
      lo_pos = rate * (lo(i) - x);
      hi_pos = rate * (hi(i) - x);
      violation = std::max(violation, std::max(lo(i) - x, x - hi(i)));
    }
    const double v = vmax(i);
    double l = std::max(lo_pos, -v);
    double u = std::min(hi_pos, v);
    if (l > u) l = u = hi_pos < -v ? hi_pos : lo_pos;
    lower.data()[i] = l;
    upper.data()[i] = u;
  }
  return violation;
}

}  // namespace

void register_limits(nb::module_& m) {
  m.def("joint_bounds", &joint_bounds, nb::arg("q"), nb::arg("iq"), nb::arg("lo"), nb::arg("hi"),
        nb::arg("vmax"), nb::arg("rate"), nb::arg("lower").noconvert(),
        nb::arg("upper").noconvert(),
        "Writes a joint limit's velocity box (no acceleration limits) into lower and upper, "
        "one entry a row (iq: the row's index in q, -1 for a joint without position limits), "
        "and returns how far q is outside [lo, hi] (0 inside). See "
        "hqp.tasks.limits.JointLimit.");
}

}  // namespace hqp_robots
