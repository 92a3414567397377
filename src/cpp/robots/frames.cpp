// hqp.robots._distances.frame_rows: a frame's error against a target pose and
// its Jacobian, in one call against Pinocchio's C++ API (the robots layer).
//
// The numpy reference is hqp.robots.state.RobotState._frame_error_python, which
// makes the same Pinocchio calls from Python; tests/test_distance_kernel.py holds
// the two equal. Conventions (desired minus actual, J = -de/dq):
//   position:    e = p* - p,            J = J_v (LOCAL_WORLD_ALIGNED)
//   orientation: e = -log3(R*^T R),     J = Jlog3(R*^T R) J_w (LOCAL)
//   pose:        e = -log6(T*^-1 T),    J = Jlog6(T*^-1 T) J (LOCAL)
#include "unwrap.hpp"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/spatial/explog.hpp>

#include <cstdint>

namespace nb = nanobind;

namespace hqp_robots {
namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using OutVector = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using OutMatrix = nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

enum Mode : int { kPosition = 0, kOrientation = 1, kPose = 2 };

void frame_rows(nb::handle model_obj, nb::handle data_obj, std::int64_t frame, int mode,
                nb::handle target_obj, OutVector e_out, OutMatrix J_out) {
  const auto& model = unwrap<pinocchio::Model>(model_obj, "Model");
  auto& data = unwrap<pinocchio::Data>(data_obj, "Data");
  const auto& target = unwrap<pinocchio::SE3>(target_obj, "SE3");
  if (frame < 0 || frame >= std::int64_t(model.nframes)) {
    throw nb::index_error("frame_rows: no such frame index");
  }
  if (mode != kPosition && mode != kOrientation && mode != kPose) {
    throw nb::value_error("frame_rows: mode must be 0 (position), 1 (orientation) or 2 (pose)");
  }
  const Eigen::Index m = mode == kPose ? 6 : 3;
  const Eigen::Index nv = model.nv;
  if (e_out.shape(0) != std::size_t(m) || J_out.shape(0) != std::size_t(m) ||
      J_out.shape(1) != std::size_t(nv)) {
    throw nb::value_error("frame_rows: e must be (m,) and J (m, nv), m = 6 for a pose, else 3");
  }
  Eigen::Map<Eigen::VectorXd> e(e_out.data(), m);
  Eigen::Map<RowMatrix> J(J_out.data(), m, nv);

  const auto fid = pinocchio::FrameIndex(frame);
  pinocchio::Data::Matrix6x J6 = pinocchio::Data::Matrix6x::Zero(6, nv);
  if (mode == kPosition) {
    // getFrameJacobian also refreshes data.oMf[fid] from data.oMi, as from Python.
    pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED, J6);
    e = target.translation() - data.oMf[fid].translation();
    J = J6.topRows<3>();
    return;
  }
  pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL, J6);
  const pinocchio::SE3& T = data.oMf[fid];
  if (mode == kOrientation) {
    const Eigen::Matrix3d R_err = target.rotation().transpose() * T.rotation();
    Eigen::Matrix3d Jlog;
    pinocchio::Jlog3(R_err, Jlog);
    e = -pinocchio::log3(R_err);
    J.noalias() = Jlog * J6.bottomRows<3>();
    return;
  }
  const pinocchio::SE3 T_err = target.actInv(T);
  Eigen::Matrix<double, 6, 6> Jlog;
  pinocchio::Jlog6(T_err, Jlog);
  e = -pinocchio::log6(T_err).toVector();
  J.noalias() = Jlog * J6;
}

}  // namespace

void register_frames(nb::module_& m) {
  m.def("frame_rows", &frame_rows, nb::arg("model"), nb::arg("data"), nb::arg("frame"),
        nb::arg("mode"), nb::arg("target"), nb::arg("e").noconvert(), nb::arg("J").noconvert(),
        "Writes a frame's error e (m,) and Jacobian J = -de/dq (m, nv) against a target pose; "
        "mode 0 position, 1 orientation, 2 pose (m = 6, else 3). data must hold the joint "
        "Jacobians. See hqp.robots.state.RobotState.frame_error.");
}

}  // namespace hqp_robots
