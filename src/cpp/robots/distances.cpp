// Python module hqp.robots._distances: the closest points between a robot's
// collision bodies and obstacles, and their rows J_d = n^T J_p, in one call
// against Pinocchio's and coal's C++ API (the robots layer; the solver core,
// hqp._cascade, knows nothing of this).
//
// It works on the very objects the Python side holds: pinocchio.Model, Data,
// GeometryModel and GeometryData are boost.python objects, whose C++ instances
// boost.python's registry hands out (the registry lives in libboost_python,
// shared with Pinocchio's own module). The build must therefore use the same
// Pinocchio, coal and Boost as the installed `pin` wheel: the module exports
// the versions it was built against, and hqp.robots.distances uses it only
// when they match the ones imported (otherwise the numpy reference runs).
//
// The numpy reference is hqp.robots.state.RobotState._distance_arrays_python;
// tests/test_distance_kernel.py holds the two equal.
#include "input.hpp"
#include "unwrap.hpp"

#include <boost/python.hpp>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/collision/distance.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/geometry.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/algorithm/geometry.hpp>

#include <cmath>
#include <string>
#include <vector>

#include <coal/config.hh>
#include <pinocchio/config.hpp>

namespace nb = nanobind;
namespace bp = boost::python;

namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrix3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
// The inputs are C-order arrays of the library's own making.
using hqp_robots::Input;
using IndexArray = Input<std::int64_t>;
using BoolArray = Input<bool>;
using Points = Input<double, 3>;
using Radii = Input<double>;

using hqp_robots::unwrap;

// As in distances.py: below this length a normal from coal is treated as
// missing; a distance of this size or more (EPA's -DBL_MAX, or NaN) is a failed
// query, computed again at the looser EPA tolerances, else bounding spheres.
constexpr double kMinNormal = 1e-12;
constexpr double kFailedQuery = 1e100;
constexpr double kEpaRetryTolerances[] = {1e-10, 1e-8, 1e-6};

bool failed(const coal::DistanceResult& result) {
  return !(std::abs(result.min_distance) < kFailedQuery);
}

void reset_guess(coal::DistanceRequest& request) {
  request.cached_gjk_guess = Eigen::Vector3d(1.0, 0.0, 0.0);
  request.cached_support_func_guess.setZero();
}

// Pair k again at each retry tolerance until coal succeeds (the request's own
// tolerance restored); whether one did.
bool recompute_failed(const pinocchio::GeometryModel& geom_model,
                      pinocchio::GeometryData& geom_data, std::size_t k) {
  auto& request = geom_data.distanceRequests[k];
  const auto tolerance = request.epa_tolerance;
  bool ok = false;
  for (double retry : kEpaRetryTolerances) {
    request.epa_tolerance = retry;
    reset_guess(request);
    if (!failed(pinocchio::computeDistance(geom_model, geom_data, pinocchio::PairIndex(k)))) {
      ok = true;
      break;
    }
  }
  request.epa_tolerance = tolerance;
  return ok;
}

// distances.bounding_pair: two bounding spheres' lower bound, for a pair coal
// failed on at every tolerance.
struct Bounding {
  double d;
  Eigen::Vector3d p, q, n;
};

Bounding bounding_pair(const Eigen::Vector3d& body_centre, double body_radius,
                       const Eigen::Vector3d& other_centre, double other_radius) {
  const Eigen::Vector3d gap = body_centre - other_centre;
  const double length = std::sqrt(gap.dot(gap));
  const Eigen::Vector3d n = length >= kMinNormal ? Eigen::Vector3d(gap / length)
                                                 : Eigen::Vector3d::UnitZ();
  return {length - body_radius - other_radius, body_centre - body_radius * n,
          other_centre + other_radius * n, n};
}

// What a query returns, the K pairs' quantities packed into two flat buffers,
// each quantity a contiguous block (numpy views of one buffer cost a fraction
// of one exported array each, about 1.5 µs an array here); distances._views
// reads them back:
//   floats: d (K) | P (K, 3) | Q (K, 3) | N (K, 3) | J (K, nv), row-major
//   ints:   first body (K) | second body or obstacle (K)
struct Packed {
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> ints;
  Eigen::VectorXd floats;
  Eigen::Map<Eigen::VectorXd> d;
  Eigen::Map<RowMatrix3> P, Q, N;
  Eigen::Map<RowMatrix> J;

  Packed(Eigen::Index K, Eigen::Index nv)
      : ints(2 * K),
        floats(K * (10 + nv)),
        d(floats.data(), K),
        P(floats.data() + K, K, 3),
        Q(floats.data() + 4 * K, K, 3),
        N(floats.data() + 7 * K, K, 3),
        J(floats.data() + 10 * K, K, nv) {}
};

// One query: every (body, obstacle) pair in `pairs` (index body * m + obstacle
// into the world's collision pairs), distances from coal through Pinocchio,
// witnesses and rows for those within max_distance.
nb::tuple obstacle_pairs(nb::handle model_obj, nb::handle data_obj, nb::handle geom_model_obj,
                         nb::handle geom_data_obj, nb::handle placements_obj,
                         nb::handle pairs_obj, nb::handle gjk_obj, double max_distance,
                         nb::handle local_centres_obj, nb::handle body_radii_obj,
                         nb::handle obstacle_radii_obj) {
  const IndexArray pairs(pairs_obj, "obstacle_pairs: pairs (int64)", true);
  const BoolArray gjk(gjk_obj, "obstacle_pairs: gjk (bool)", true);
  const Points local_centres(local_centres_obj, "obstacle_pairs: local_centres (float64)", true);
  const Radii body_radii(body_radii_obj, "obstacle_pairs: body_radii (float64)", true);
  const Radii obstacle_radii(obstacle_radii_obj, "obstacle_pairs: obstacle_radii (float64)", true);
  const auto& model = unwrap<pinocchio::Model>(model_obj, "Model");
  const auto& data = unwrap<pinocchio::Data>(data_obj, "Data");
  const auto& geom_model = unwrap<pinocchio::GeometryModel>(geom_model_obj, "GeometryModel");
  auto& geom_data = unwrap<pinocchio::GeometryData>(geom_data_obj, "GeometryData");

  const nb::sequence placements = nb::borrow<nb::sequence>(placements_obj);
  const std::size_t m = nb::len(placements);
  const std::size_t n_objects = geom_model.geometryObjects.size();
  if (m == 0 || n_objects < m) throw nb::value_error("obstacle_pairs: no obstacles in the world");
  const std::size_t n_bodies = n_objects - m;
  if (local_centres.size() != n_bodies ||
      gjk.size() != n_bodies * m || geom_model.collisionPairs.size() != n_bodies * m ||
      body_radii.size() != n_bodies || obstacle_radii.size() != m) {
    throw nb::value_error("obstacle_pairs: shapes do not match the world");
  }

  pinocchio::updateGeometryPlacements(model, data, geom_model, geom_data);
  for (std::size_t o = 0; o < m; ++o) {
    geom_data.oMg[n_bodies + o] = unwrap<pinocchio::SE3>(placements[o], "SE3");
  }

  const std::size_t count = pairs.size();
  std::vector<std::int64_t> keep;
  keep.reserve(count);
  Eigen::VectorXd d_all(count);
  auto body_centre = [&](std::size_t body) -> Eigen::Vector3d {
    return geom_data.oMg[body].act(
        Eigen::Vector3d(local_centres(body, 0), local_centres(body, 1), local_centres(body, 2)));
  };
  // An obstacle's bounding sphere is centred on its frame origin.
  auto obstacle_centre = [&](std::size_t o) -> Eigen::Vector3d {
    return geom_data.oMg[n_bodies + o].translation();
  };
  std::vector<std::pair<std::size_t, Bounding>> lost;  // (i, fallback) of pairs coal failed on
  for (std::size_t i = 0; i < count; ++i) {
    const std::int64_t k = pairs(i);
    if (k < 0 || std::size_t(k) >= n_bodies * m) throw nb::index_error("obstacle_pairs: bad pair");
    // Start every GJK pair from coal's default guess: the same q gives the
    // same result whatever the queries before it.
    if (gjk(k)) reset_guess(geom_data.distanceRequests[k]);
    const coal::DistanceResult& result =
        pinocchio::computeDistance(geom_model, geom_data, pinocchio::PairIndex(k));
    d_all[i] = result.min_distance;
    if (failed(result)) {
      if (recompute_failed(geom_model, geom_data, std::size_t(k))) {
        d_all[i] = geom_data.distanceResults[k].min_distance;
      } else {
        const std::size_t body = std::size_t(k) / m, o = std::size_t(k) % m;
        lost.emplace_back(i, bounding_pair(body_centre(body), body_radii(body),
                                           obstacle_centre(o), obstacle_radii(o)));
        d_all[i] = lost.back().second.d;
      }
    }
    if (d_all[i] <= max_distance) keep.push_back(std::int64_t(i));
  }

  const Eigen::Index K = Eigen::Index(keep.size());
  const Eigen::Index nv = model.nv;
  Packed out(K, nv);
  auto& [ints, floats, d, P, Q, N, J] = out;
  auto bodies = ints.head(K);
  auto obstacles = ints.tail(K);
  pinocchio::Data::Matrix6x J_joint(6, nv);
  for (Eigen::Index r = 0; r < K; ++r) {
    const std::int64_t i = keep[r];
    const std::int64_t k = pairs(i);
    const std::size_t body = std::size_t(k) / m, obstacle = std::size_t(k) % m;
    const coal::DistanceResult& result = geom_data.distanceResults[k];
    bodies[r] = std::int64_t(body);
    obstacles[r] = std::int64_t(obstacle);
    d[r] = d_all[i];
    Eigen::Vector3d p = result.nearest_points[0];
    Q.row(r) = result.nearest_points[1].transpose();
    Eigen::Vector3d n = -result.normal;  // coal's normal points from the body (o1) to the obstacle
    for (const auto& [j, fallback] : lost) {
      if (j == std::size_t(i)) {
        p = fallback.p;
        Q.row(r) = fallback.q.transpose();
        n = fallback.n;
      }
    }
    P.row(r) = p.transpose();
    if (std::sqrt(n.squaredNorm()) < kMinNormal) {
      // No normal (two capsules whose axes cross): the obstacle's centre to the body's.
      n = body_centre(body) - obstacle_centre(obstacle);
      if (std::sqrt(n.squaredNorm()) < kMinNormal) n = Eigen::Vector3d::UnitZ();
    }
    n /= std::sqrt(n.squaredNorm());
    N.row(r) = n.transpose();
    // n^T (v + w x p) = [n; p x n]^T [v; w], [v; w] the body joint's columns of
    // data.J (WORLD convention), zero on the joints that do not support it.
    const Eigen::Vector3d pxn = p.cross(n);
    J_joint.setZero();
    pinocchio::getJointJacobian(model, data, geom_model.geometryObjects[body].parentJoint,
                                pinocchio::WORLD, J_joint);
    J.row(r) = n.transpose() * J_joint.topRows<3>() + pxn.transpose() * J_joint.bottomRows<3>();
  }
  return nb::make_tuple(std::move(out.ints), std::move(out.floats));
}

// The self-collision pairs `candidates` (indices into the collision model's
// pairs) of the robot's own geometry data, its placements already updated:
// distances, witnesses and rows J_d = n^T (J_a(p) - J_b(q)) of those within
// max_distance. The numpy reference is RobotState.self_distances's loop.
nb::tuple self_pairs(nb::handle model_obj, nb::handle data_obj, nb::handle geom_model_obj,
                     nb::handle geom_data_obj, nb::handle candidates_obj, double max_distance,
                     nb::handle centres_obj, nb::handle radii_obj) {
  const IndexArray candidates(candidates_obj, "self_pairs: candidates (int64)", true);
  const Points centres(centres_obj, "self_pairs: centres (float64)", true);
  const Radii radii(radii_obj, "self_pairs: radii (float64)", true);
  const auto& model = unwrap<pinocchio::Model>(model_obj, "Model");
  const auto& data = unwrap<pinocchio::Data>(data_obj, "Data");
  const auto& geom_model = unwrap<pinocchio::GeometryModel>(geom_model_obj, "GeometryModel");
  auto& geom_data = unwrap<pinocchio::GeometryData>(geom_data_obj, "GeometryData");
  const std::size_t n_objects = geom_model.geometryObjects.size();
  if (centres.size() != n_objects || radii.size() != n_objects) {
    throw nb::value_error("self_pairs: shapes do not match the collision model");
  }
  auto centre = [&](std::size_t g) {
    return Eigen::Vector3d(centres(g, 0), centres(g, 1), centres(g, 2));
  };
  const std::size_t count = candidates.size();
  // Every candidate from coal's default guess (see obstacle_pairs).
  for (std::size_t i = 0; i < count; ++i) {
    const std::int64_t k = candidates(i);
    if (k < 0 || std::size_t(k) >= geom_model.collisionPairs.size()) {
      throw nb::index_error("self_pairs: bad pair");
    }
    reset_guess(geom_data.distanceRequests[k]);
  }
  struct Found {
    std::size_t k;
    double d;
    Eigen::Vector3d p, q, n;
  };
  std::vector<Found> found;
  found.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t k = std::size_t(candidates(i));
    const auto& pair = geom_model.collisionPairs[k];
    const coal::DistanceResult* result =
        &pinocchio::computeDistance(geom_model, geom_data, pinocchio::PairIndex(k));
    if (failed(*result)) {
      if (recompute_failed(geom_model, geom_data, k)) {
        result = &geom_data.distanceResults[k];
      } else {
        const Bounding b =
            bounding_pair(centre(pair.first), radii(pair.first), centre(pair.second),
                          radii(pair.second));
        if (b.d <= max_distance) found.push_back({k, b.d, b.p, b.q, b.n});
        continue;
      }
    }
    if (result->min_distance > max_distance) continue;
    found.push_back({k, result->min_distance, result->nearest_points[0],
                     result->nearest_points[1], -result->normal});
  }
  const Eigen::Index K = Eigen::Index(found.size());
  const Eigen::Index nv = model.nv;
  Packed out(K, nv);  // ints: a | b
  auto& [ints, floats, d, P, Q, N, J] = out;
  pinocchio::Data::Matrix6x J_a(6, nv), J_b(6, nv);
  for (Eigen::Index r = 0; r < K; ++r) {
    const Found& f = found[std::size_t(r)];
    const auto& pair = geom_model.collisionPairs[f.k];
    const std::size_t a = pair.first, b = pair.second;
    ints[r] = std::int64_t(a);
    ints[K + r] = std::int64_t(b);
    d[r] = f.d;
    P.row(r) = f.p.transpose();
    Q.row(r) = f.q.transpose();
    Eigen::Vector3d n = f.n;
    if (std::sqrt(n.squaredNorm()) < kMinNormal) {
      // Capsules whose axes cross: b's centre to a's.
      n = centre(a) - centre(b);
      if (std::sqrt(n.squaredNorm()) < kMinNormal) n = Eigen::Vector3d::UnitZ();
    }
    n /= std::sqrt(n.squaredNorm());
    N.row(r) = n.transpose();
    J_a.setZero();
    J_b.setZero();
    pinocchio::getJointJacobian(model, data, geom_model.geometryObjects[a].parentJoint,
                                pinocchio::WORLD, J_a);
    pinocchio::getJointJacobian(model, data, geom_model.geometryObjects[b].parentJoint,
                                pinocchio::WORLD, J_b);
    const Eigen::Vector3d pxn = f.p.cross(n), qxn = f.q.cross(n);
    J.row(r) = (n.transpose() * J_a.topRows<3>() + pxn.transpose() * J_a.bottomRows<3>()) -
               (n.transpose() * J_b.topRows<3>() + qxn.transpose() * J_b.bottomRows<3>());
  }
  return nb::make_tuple(std::move(out.ints), std::move(out.floats));
}

}  // namespace

NB_MODULE(_distances, m) {
  m.doc() =
      "The robots layer's compiled kernel (Pinocchio + coal, C++): closest points and distance "
      "rows of robot-obstacle and self pairs, frame errors with their Jacobians, and joint "
      "limits' velocity boxes.";
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  m.attr("COAL_VERSION") = COAL_VERSION;
  m.attr("BOOST_VERSION") = BOOST_VERSION;
  m.def("obstacle_pairs", &obstacle_pairs, nb::arg("model"), nb::arg("data"),
        nb::arg("geom_model"), nb::arg("geom_data"), nb::arg("placements"), nb::arg("pairs"),
        nb::arg("gjk"), nb::arg("max_distance"), nb::arg("local_centres"),
        nb::arg("body_radii"), nb::arg("obstacle_radii"),
        "(ints, floats): body | obstacle, and d | P | Q | N | J, of the K pairs within "
        "max_distance, each block contiguous; see "
        "hqp.robots.state.RobotState._distance_arrays.");
  m.def("self_pairs", &self_pairs, nb::arg("model"), nb::arg("data"), nb::arg("geom_model"),
        nb::arg("geom_data"), nb::arg("candidates"), nb::arg("max_distance"),
        nb::arg("centres"), nb::arg("radii"),
        "(ints, floats): a | b, and d | P | Q | N | J, of the candidate self pairs within "
        "max_distance, in candidate order; see hqp.robots.state.RobotState.self_distances.");
  hqp_robots::register_frames(m);
  hqp_robots::register_limits(m);
}
