// Python module hqp._cascade: the compiled cascade behind hqp.backends.compiled.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "buffer.hpp"
#include "cascade.hpp"
#include "steps.hpp"

namespace nb = nanobind;

namespace {

using hqp::Buffer;

using Array2 = nb::ndarray<const double, nb::ndim<2>, nb::device::cpu>;
using Array1 = nb::ndarray<const double, nb::ndim<1>, nb::device::cpu>;

const char* method_name(hqp::Method method) {
  switch (method) {
    case hqp::Method::SVD:
      return "svd";
    case hqp::Method::QP:
      return "qp";
    case hqp::Method::None:
      return "none";
  }
  return "none";
}

// Views the arrays in place (any strides, C or Fortran order); other dtypes
// and array-likes are converted to float64, which copies.
struct Parsed {
  std::vector<hqp::LevelInput> levels;
  std::vector<std::unique_ptr<Buffer>> buffers;  // float64 arrays, viewed in place
  std::vector<Array2> matrices;  // keep converted arrays alive
  std::vector<Array1> vectors;
};

[[noreturn]] void bad_level(size_t k, const std::string& what) {
  throw nb::value_error(("level " + std::to_string(k) + ": " + what).c_str());
}

template <class Array>
bool take(nb::handle obj, Array& out) {
  return nb::try_cast<Array>(obj, out, /*convert=*/true);
}

Parsed parse(nb::handle levels_obj) {
  if (!nb::isinstance<nb::sequence>(levels_obj) || nb::isinstance<nb::str>(levels_obj)) {
    throw nb::type_error("levels must be a sequence of (A, b, C, lower, upper) tuples");
  }
  nb::sequence seq = nb::borrow<nb::sequence>(levels_obj);
  const size_t count = nb::len(seq);
  Parsed parsed;
  parsed.levels.resize(count);
  parsed.matrices.reserve(2 * count);
  parsed.vectors.reserve(3 * count);
  for (size_t k = 0; k < count; ++k) {
    nb::object item = seq[k];
    if (!nb::isinstance<nb::sequence>(item) || nb::len(item) != 5) {
      bad_level(k, "expected a tuple (A, b, C, lower, upper), entries may be None");
    }
    hqp::LevelInput& level = parsed.levels[k];
    const char* names[5] = {"A", "b", "C", "lower", "upper"};
    for (int i = 0; i < 5; ++i) {
      nb::object entry = item[i];
      if (entry.is_none()) continue;
      auto buffer = std::make_unique<Buffer>();
      if (buffer->get<double>(entry.ptr(), (i == 0 || i == 2) ? 2 : 1)) {
        const Buffer& b = *buffer;
        if (i == 0 || i == 2) {
          hqp::StridedMatrix view(b.data(), b.shape(0), b.shape(1),
                                  Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>(b.stride(1),
                                                                                b.stride(0)));
          (i == 0 ? level.A : level.C).emplace(view);
        } else {
          hqp::StridedVector view(b.data(), b.shape(0),
                                  Eigen::InnerStride<Eigen::Dynamic>(b.stride(0)));
          (i == 1 ? level.b : i == 3 ? level.lower : level.upper).emplace(view);
        }
        parsed.buffers.push_back(std::move(buffer));
        continue;
      }
      buffer.reset();  // not a float64 array of that rank: the converting import below
      if (i == 0 || i == 2) {
        Array2 array;
        if (!take(entry, array)) bad_level(k, std::string(names[i]) + " must be a 2-D float array");
        parsed.matrices.push_back(array);
        hqp::StridedMatrix view(array.data(), Eigen::Index(array.shape(0)),
                                Eigen::Index(array.shape(1)),
                                Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>(array.stride(1),
                                                                              array.stride(0)));
        (i == 0 ? level.A : level.C).emplace(view);
      } else {
        Array1 array;
        if (!take(entry, array)) bad_level(k, std::string(names[i]) + " must be a 1-D float array");
        parsed.vectors.push_back(array);
        hqp::StridedVector view(array.data(), Eigen::Index(array.shape(0)),
                                Eigen::InnerStride<Eigen::Dynamic>(array.stride(0)));
        (i == 1 ? level.b : i == 3 ? level.lower : level.upper).emplace(view);
      }
    }
  }
  return parsed;
}

// Wraps a Python callable fallback(P, q, G, h, A, b) -> (y | None, name | None).
hqp::Fallback make_fallback(nb::object callable) {
  if (callable.is_none()) return {};
  return [callable](const hqp::ReferenceQP& qp, Eigen::VectorXd& y, std::string& name) -> bool {
    nb::gil_scoped_acquire gil;
    try {
      nb::object out = callable(nb::cast(qp.P), nb::cast(qp.q), nb::cast(qp.G), nb::cast(qp.h),
                                nb::cast(qp.A), nb::cast(qp.b));
      nb::tuple pair = nb::cast<nb::tuple>(out);
      if (nb::len(pair) != 2 || pair[0].is_none()) return false;
      y = nb::cast<Eigen::VectorXd>(pair[0]);
      name = pair[1].is_none() ? std::string() : nb::cast<std::string>(pair[1]);
      return true;
    } catch (nb::python_error& error) {
      // A control loop must not crash on a broken fallback: report, count as failed.
      error.discard_as_unraisable("hqp._cascade fallback");
      return false;
    } catch (const std::exception&) {
      return false;
    }
  };
}

using Out1 = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Out2 = nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

nb::tuple solve(hqp::Cascade& cascade, nb::handle levels, nb::handle damping, bool warm_start,
                nb::object fallback, int max_qp_iterations, double damping_scale,
                double step_trust, double step_ratio, double spanned_ratio,
                nb::object phi_dot, nb::object x_out, nb::object partial_out) {
  Parsed parsed = parse(levels);
  hqp::Options options;
  // One λ for every level, or one per level.
  double lam = 0.0;
  if (nb::try_cast<double>(damping, lam, /*convert=*/true)) {
    options.damping.assign(parsed.levels.size(), lam);
  } else if (!nb::try_cast<std::vector<double>>(damping, options.damping, true)) {
    throw nb::type_error("damping must be a number or a sequence of numbers");
  }
  options.damping_scale = damping_scale;
  options.step_trust = step_trust;
  options.step_ratio = step_ratio;
  options.spanned_ratio = spanned_ratio;
  if (!phi_dot.is_none()) {
    Array1 phi;
    if (!take(phi_dot, phi)) throw nb::type_error("phi_dot must be a 1-D float array");
    options.phi_dot = hqp::StridedVector(phi.data(), Eigen::Index(phi.shape(0)),
                                         Eigen::InnerStride<Eigen::Dynamic>(phi.stride(0)));
  }
  options.warm_start = warm_start;
  options.max_qp_iterations = max_qp_iterations;
  const std::string error = hqp::validate(parsed.levels, options);
  if (!error.empty()) throw nb::value_error(error.c_str());
  const hqp::Fallback callback = make_fallback(fallback);
  hqp::Result result;
  {
    nb::gil_scoped_release release;
    result = cascade.solve(parsed.levels, options, callback);
  }
  nb::list methods, solvers, times, failed;
  for (hqp::Method method : result.methods) methods.append(method_name(method));
  for (const std::string& solver : result.solvers) {
    solvers.append(solver.empty() ? nb::none() : nb::cast(solver));
  }
  for (double t : result.times) times.append(t);
  for (int k : result.failed) failed.append(k);
  nb::list lambdas;
  for (double lam : result.damping) lambdas.append(lam);
  // x and the per-level points go into the caller's arrays when given (cheaper
  // than exporting new ones), else into new arrays; partial is one
  // (levels × n) array either way.
  const Eigen::Index n = result.x.size();
  const Eigen::Index k = static_cast<Eigen::Index>(result.partial.size());
  Out1 x_array;
  Out2 partial_array;
  nb::object x_obj, partial_obj;
  if (!x_out.is_none() && nb::try_cast(x_out, x_array, false) && x_array.shape(0) == size_t(n)) {
    Eigen::Map<Eigen::VectorXd>(x_array.data(), n) = result.x;
    x_obj = x_out;
  } else {
    x_obj = nb::cast(std::move(result.x));
  }
  using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  if (!partial_out.is_none() && nb::try_cast(partial_out, partial_array, false) &&
      partial_array.shape(0) == size_t(k) && partial_array.shape(1) == size_t(n)) {
    Eigen::Map<RowMatrix> P(partial_array.data(), k, n);
    for (Eigen::Index i = 0; i < k; ++i) P.row(i) = result.partial[size_t(i)].transpose();
    partial_obj = partial_out;
  } else {
    RowMatrix P(k, n);
    for (Eigen::Index i = 0; i < k; ++i) P.row(i) = result.partial[size_t(i)].transpose();
    partial_obj = nb::cast(std::move(P));
  }
  return nb::make_tuple(x_obj, methods, solvers, times, failed, result.minimum_norm, partial_obj,
                        lambdas);
}


// ||(A − J_last) r||₂: the priority guard's drift of a goal task, ½ dt times this
// (hqp.control.guard.PriorityGuard.scales; its numpy expression is the reference).
double drift_norm(nb::handle A_obj, nb::handle J_obj, nb::handle r_obj) {
  Buffer A, J, r;
  if (!A.get<double>(A_obj.ptr(), 2) || !J.get<double>(J_obj.ptr(), 2) ||
      !r.get<double>(r_obj.ptr(), 1)) {
    throw nb::type_error("drift_norm: A and J_last must be 2-D and r 1-D float64 arrays");
  }
  const Eigen::Index m = A.shape(0), n = A.shape(1);
  if (J.shape(0) != m || J.shape(1) != n || r.shape(0) != n) {
    throw nb::value_error("drift_norm: A and J_last (m, n) and r (n,) expected");
  }
  using Stride2 = Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>;
  const hqp::StridedMatrix Am(A.data(), m, n, Stride2(A.stride(1), A.stride(0)));
  const hqp::StridedMatrix Jm(J.data(), m, n, Stride2(J.stride(1), J.stride(0)));
  const hqp::StridedVector rv(r.data(), n, Eigen::InnerStride<Eigen::Dynamic>(r.stride(0)));
  return ((Am - Jm) * rv).norm();
}

std::vector<double> scaled_steps(nb::handle partial_obj, nb::handle x_obj,
                                 const std::vector<double>& scales, nb::handle last_steps,
                                 std::vector<double> mu, double max_factor, nb::handle steps_obj,
                                 nb::handle v_obj) {
  // partial is a Solution's read-only view: read through the buffer protocol.
  Buffer partial, x;
  Out2 steps;
  Out1 v;
  if (!partial.get<double>(partial_obj.ptr(), 2) || !x.get<double>(x_obj.ptr(), 1) ||
      !partial.c_contiguous() || !x.c_contiguous() || !nb::try_cast(steps_obj, steps, false) ||
      !nb::try_cast(v_obj, v, false)) {
    throw nb::type_error(
        "scaled_steps: partial, x, steps and v must be C-contiguous float64 arrays "
        "(steps and v writable)");
  }
  const size_t L = size_t(partial.shape(0)), n = size_t(partial.shape(1));
  if (L == 0 || size_t(x.shape(0)) != n || scales.size() != L || mu.size() != L ||
      steps.shape(0) != L || steps.shape(1) != n || v.shape(0) != n) {
    throw nb::value_error(
        "scaled_steps: partial (L, n) with L >= 1, x (n,), scales and mu of L numbers, "
        "steps (L, n) and v (n,) expected");
  }
  const Eigen::Index rows = Eigen::Index(L), cols = Eigen::Index(n);
  std::optional<Eigen::Map<const hqp::RowMatrix>> last;  // viewed, not copied
  Buffer last_array;
  if (!last_steps.is_none() && last_array.get<double>(last_steps.ptr(), 2) &&
      last_array.c_contiguous() &&
      last_array.shape(0) == rows && last_array.shape(1) == cols) {
    last.emplace(last_array.data(), rows, cols);
  }
  Eigen::Map<hqp::RowMatrix> steps_map(steps.data(), rows, cols);
  Eigen::Map<Eigen::VectorXd> v_map(v.data(), cols);
  hqp::scaled_steps(Eigen::Map<const hqp::RowMatrix>(partial.data(), rows, cols),
                    Eigen::Map<const Eigen::VectorXd>(x.data(), cols), scales,
                    last ? &*last : nullptr, mu, max_factor, steps_map, v_map);
  return mu;
}

}  // namespace

NB_MODULE(_cascade, m) {
  m.doc() =
      "Compiled strict lexicographic QP cascade of backend 'hqp' (see hqp.backends.compiled; "
      "the numpy reference is hqp.backends.cascade).";

  nb::class_<hqp::Cascade>(m, "Kernel",
                           "Workspaces and warm-start state for hierarchies of one shape.")
      .def(nb::init<>())
      .def("solve", &solve, nb::arg("levels"), nb::arg("damping") = 0.0,
           nb::arg("warm_start") = true, nb::arg("fallback") = nb::none(),
           nb::arg("max_qp_iterations") = -1, nb::arg("damping_scale") = 0.0,
           nb::arg("step_trust") = std::numeric_limits<double>::infinity(),
           nb::arg("step_ratio") = std::numeric_limits<double>::infinity(),
           nb::arg("spanned_ratio") = 0.0,
           nb::arg("phi_dot") = nb::none(), nb::arg("x_out") = nb::none(),
           nb::arg("partial_out") = nb::none(),
           "Solve levels given as (A, b, C, lower, upper) tuples (entries may be None).\n\n"
           "Returns (x, methods, solvers, times, failed, minimum_norm, partial, damping), partial\n"
           "as one (levels, n) array; x_out and partial_out (float64, C order, of those\n"
           "shapes) receive them if given.\n"
           "damping is one lambda or one per level, applied as hqp.backends.cascade does with\n"
           "DAMPING_SCALE, STEP_TRUST, STEP_RATIO, SPANNED_RATIO = damping_scale, step_trust,\n"
           "step_ratio, spanned_ratio;\n"
           "phi_dot moves the final step towards phi_dot.\n"
           "fallback, if given, is\n"
           "called as fallback(P, q, G, h, A, b) -> (y | None, solver name | None) for a QP\n"
           "the kernel fails on, posed as hqp.backends.cascade poses it to qpsolvers.\n"
           "max_qp_iterations < 0 is automatic; the GIL is released while solving.")
      .def("reset", &hqp::Cascade::reset_warm_start, "Forget the warm-start active sets.");

  m.def("drift_norm", &drift_norm, nb::arg("A"), nb::arg("J_last"), nb::arg("r"),
        "||(A - J_last) r||_2 of float64 arrays A, J_last (m, n) and r (n,), any strides: the\n"
        "priority guard's second-order drift of a goal task, over dt/2 (hqp.control.guard).");
  m.def("scaled_steps", &scaled_steps, nb::arg("partial"), nb::arg("x"), nb::arg("scales"),
        nb::arg("last_steps").none(), nb::arg("mu"), nb::arg("max_factor"), nb::arg("steps"),
        nb::arg("v"),
        "The priority guard's velocity from the cascade's partial solutions (steps.hpp;\n"
        "hqp.control.guard.PriorityGuard.velocity is the numpy reference).\n\n"
        "Writes each level's step into steps and v = sum_k s_k steps_k + s_last (x - partial_last)\n"
        "into v; returns the damping factors mu after the reversal rule (unchanged when\n"
        "last_steps is None or of another shape).");

  m.attr("KERNEL_SOLVER") = "hqp-kernel";
}
