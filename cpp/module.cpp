// bipedctl.compiled._core: the Python bindings of the compiled core (nanobind).
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <cstring>
#include <string>

#include "actuation.hpp"
#include "hzd.hpp"
#include "plants.hpp"
#include "qp.hpp"
#include "sliding.hpp"
#include "stretch.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using bipedctl::Matrix;
using bipedctl::Matrix4;
using bipedctl::Vector;

namespace
{
  // Fresh NumPy arrays through NumPy's C API: nanobind's export calls numpy.copy or
  // numpy.asarray from Python, a microsecond or two per array, and a sample returns a dozen.
  template<typename Derived>
  nb::object numpy(const Eigen::DenseBase<Derived> & value, int type, std::size_t item)
  {
    const Eigen::Matrix<typename Derived::Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>
      rows = value;
    const bool vector = Derived::ColsAtCompileTime == 1;
    npy_intp shape[2] = {static_cast<npy_intp>(rows.rows()), static_cast<npy_intp>(rows.cols())};
    PyObject * array = PyArray_SimpleNew(vector ? 1 : 2, shape, type);
    if (!array)
      throw nb::python_error();
    std::memcpy(
      PyArray_DATA(reinterpret_cast<PyArrayObject *>(array)), rows.data(),
      static_cast<std::size_t>(rows.size()) * item);
    return nb::steal(array);
  }

  template<typename Derived>
  nb::object out(const Eigen::DenseBase<Derived> & value)
  {
    return numpy(value, NPY_DOUBLE, sizeof(double));
  }

  nb::object out_int8(const Eigen::Matrix<std::int8_t, Eigen::Dynamic, 1> & value)
  {
    return numpy(value, NPY_INT8, sizeof(std::int8_t));
  }
  bipedctl::TerminalSurface terminal_surface(const std::vector<double> & values)
  {
    if (values.size() != 6)
      throw nb::value_error("a surface is (alpha, beta, w1, w2, rate_floor, error_floor)");
    return {values[0], values[1], values[2], values[3], values[4], values[5]};
  }

  // Shape checks at the boundary: the Release build has no Eigen asserts, so a wrong size
  // would read or write out of bounds instead of failing.
  std::string shape_text(Eigen::Index rows, Eigen::Index cols)
  {
    return cols < 0 ? "(" + std::to_string(rows) + ",)"
                    : "(" + std::to_string(rows) + ", " + std::to_string(cols) + ")";
  }

  void expect_size(const char * name, const Eigen::Ref<const Vector> & value, Eigen::Index size)
  {
    if (value.size() != size)
      throw nb::value_error(
        (std::string(name) + " has shape " + shape_text(value.size(), -1) + ", expected "
         + shape_text(size, -1))
          .c_str());
  }

  void expect_shape(
    const char * name, const Eigen::Ref<const Matrix> & value, Eigen::Index rows, Eigen::Index cols)
  {
    if (value.rows() != rows || value.cols() != cols)
      throw nb::value_error(
        (std::string(name) + " has shape " + shape_text(value.rows(), value.cols())
         + ", expected " + shape_text(rows, cols))
          .c_str());
  }

  /// A plant step's (q, v, tau) against the model's sizes.
  template<typename Stepper>
  void expect_state(
    const Stepper & stepper, const Eigen::Ref<const Vector> & q, const Eigen::Ref<const Vector> & v,
    const Eigen::Ref<const Vector> & tau)
  {
    expect_size("q", q, stepper.nq());
    expect_size("v", v, stepper.nv());
    expect_size("tau", tau, stepper.nv());
  }
} // namespace

NB_MODULE(_core, m)
{
  if (_import_array() < 0)
    throw nb::python_error();
  m.doc() = "The compiled core of bipedctl: plant steps, kinematics and actuation in C++.";
  m.attr("pinocchio_version") = BIPEDCTL_PINOCCHIO_VERSION;
  // Stretch.run's end codes (StretchEnd).
  m.attr("STRETCH_PYTHON_SAMPLE") = static_cast<int>(bipedctl::StretchEnd::python_sample);
  m.attr("STRETCH_LENGTH") = static_cast<int>(bipedctl::StretchEnd::length);
  m.attr("STRETCH_STEP_GUARDS") = static_cast<int>(bipedctl::StretchEnd::step_guards);

  nb::class_<bipedctl::Landmarks>(m, "Landmarks")
    .def(nb::init<const std::string &, const std::vector<int> &>(), "model_text"_a, "frames"_a)
    .def(
      "at",
      [](bipedctl::Landmarks & self, const Eigen::Ref<const Vector> & q) {
        expect_size("q", q, self.nq());
        return out(self.at(q));
      },
      "q"_a);

  nb::class_<bipedctl::CoulombStepper>(m, "CoulombStepper")
    .def(
      nb::init<const std::string &, const std::vector<int> &, const Matrix &, double, double, int,
               double, double, double>(),
      "model_text"_a, "joints"_a, "local_points"_a, "friction_coefficient"_a, "tolerance_Ns"_a,
      "max_iterations"_a, "damping"_a, "slip_speed_mps"_a, "loaded_tolerances"_a)
    .def(
      "step",
      [](bipedctl::CoulombStepper & self, const Eigen::Ref<const Vector> & q, const Eigen::Ref<const Vector> & v,
         const Eigen::Ref<const Vector> & tau, double dt_s) {
        expect_state(self, q, v, tau);
        auto [q_next, v_next] = self.step(q, v, tau, dt_s);
        return nb::make_tuple(out(q_next), out(v_next));
      },
      "q"_a, "v"_a, "tau"_a, "dt_s"_a)
    .def(
      "step_and_report",
      [](bipedctl::CoulombStepper & self, const Eigen::Ref<const Vector> & q, const Eigen::Ref<const Vector> & v,
         const Eigen::Ref<const Vector> & tau, double dt_s) {
        expect_state(self, q, v, tau);
        auto [q_next, v_next] = self.step(q, v, tau, dt_s);
        return nb::make_tuple(
          out(q_next), out(v_next), out(self.point_forces), out_int8(self.point_status),
          out(self.foot_forces), out(self.foot_moments), out(self.landmarks));
      },
      "q"_a, "v"_a, "tau"_a, "dt_s"_a,
      "step, then (q⁺, v⁺, point forces, statuses, foot forces, foot moments, landmarks).")
    .def("report", &bipedctl::CoulombStepper::report, "foot_of_point"_a, "sole_of_group"_a, "landmark_frames"_a)
    .def_prop_rw(
      "impulses", [](const bipedctl::CoulombStepper & s) { return out(s.impulses); },
      [](bipedctl::CoulombStepper & s, const Vector & value) { s.impulses = value; })
    .def_prop_ro("point_forces", [](const bipedctl::CoulombStepper & s) { return out(s.point_forces); })
    .def_prop_ro("point_status", [](const bipedctl::CoulombStepper & s) { return out_int8(s.point_status); })
    .def_prop_ro("heights", [](const bipedctl::CoulombStepper & s) { return out(s.heights); })
    .def_prop_ro(
      "point_velocities", [](const bipedctl::CoulombStepper & s) { return out(s.point_velocities); })
    .def_prop_ro(
      "free_velocity", [](const bipedctl::CoulombStepper & s) { return out(s.free_velocity); })
    .def_prop_ro(
      "group_moments", [](const bipedctl::CoulombStepper & s) { return out(s.group_moments); })
    .def_prop_ro("foot_forces", [](const bipedctl::CoulombStepper & s) { return out(s.foot_forces); })
    .def_prop_ro("foot_moments", [](const bipedctl::CoulombStepper & s) { return out(s.foot_moments); })
    .def_prop_ro("landmarks", [](const bipedctl::CoulombStepper & s) { return out(s.landmarks); })
    .def_ro("iterations", &bipedctl::CoulombStepper::iterations)
    .def_ro("converged", &bipedctl::CoulombStepper::converged)
    .def_rw("steps", &bipedctl::CoulombStepper::steps)
    .def_rw("unconverged_steps", &bipedctl::CoulombStepper::unconverged_steps)
    .def_rw("worst_residual", &bipedctl::CoulombStepper::worst_residual);

  nb::class_<bipedctl::IdealStepper>(m, "IdealStepper")
    .def(
      nb::init<const std::string &, double, double, double, int>(), "model_text"_a,
      "absolute_accuracy"_a, "relative_accuracy"_a, "mu"_a, "max_iterations"_a)
    .def(
      "hold", &bipedctl::IdealStepper::hold, "flat"_a, "joints"_a, "placements"_a, "anchors"_a,
      "kp_per_s2"_a, "kd_per_s"_a, "force_map"_a, "moment_map"_a)
    .def(
      "step",
      [](bipedctl::IdealStepper & self, const Eigen::Ref<const Vector> & q, const Eigen::Ref<const Vector> & v,
         const Eigen::Ref<const Vector> & tau, double dt_s) {
        expect_state(self, q, v, tau);
        auto [q_next, v_next] = self.step(q, v, tau, dt_s);
        return nb::make_tuple(out(q_next), out(v_next));
      },
      "q"_a, "v"_a, "tau"_a, "dt_s"_a)
    .def_prop_ro("point_forces", [](const bipedctl::IdealStepper & s) { return out(s.point_forces); })
    .def_prop_ro("foot_moments", [](const bipedctl::IdealStepper & s) { return out(s.foot_moments); });

  nb::class_<bipedctl::RootedModel>(m, "RootedModel")
    .def(
      nb::init<const std::string &, const Matrix &, const Vector &, int>(), "model_text"_a,
      "to_rooted"_a, "rooted_offset"_a, "swing_foot_frame"_a)
    .def(
      "evaluate",
      [](bipedctl::RootedModel & self, const Eigen::Ref<const Vector> & theta,
         const Eigen::Ref<const Vector> & dtheta) {
        expect_size("theta", theta, self.coordinates());
        expect_size("dtheta", dtheta, self.coordinates());
        auto r = self.evaluate(theta, dtheta);
        return nb::make_tuple(
          out(r.D), out(r.h), out(r.swing_foot_position), out(r.swing_foot_jacobian),
          out(r.swing_foot_drift));
      },
      "theta"_a, "dtheta"_a)
    .def(
      "center_of_mass",
      [](bipedctl::RootedModel & self, const Eigen::Ref<const Vector> & theta,
         const Eigen::Ref<const Vector> & dtheta) {
        expect_size("theta", theta, self.coordinates());
        expect_size("dtheta", dtheta, self.coordinates());
        auto c = self.center_of_mass(theta, dtheta);
        return nb::make_tuple(out(c.position), out(c.jacobian), out(c.drift));
      },
      "theta"_a, "dtheta"_a);

  nb::class_<bipedctl::StanceMaps>(m, "StanceMaps")
    .def(
      "__init__",
      [](bipedctl::StanceMaps * self, const Matrix & B, const Matrix & ssp_torque_map,
         const Vector & ssp_swing_column, int stance_ankle, int swing_ankle,
         const Matrix & dsp_kkt, const Matrix & dsp_torque_map,
         double moving_mass_kg, std::shared_ptr<bipedctl::RootedModel> rooted) {
        new (self) bipedctl::StanceMaps{B, ssp_torque_map, ssp_swing_column, stance_ankle,
                                        swing_ankle, dsp_kkt, dsp_torque_map,
                                        moving_mass_kg, std::move(rooted)};
      },
      "B"_a, "ssp_torque_map"_a, "ssp_swing_column"_a, "stance_ankle"_a, "swing_ankle"_a,
      "dsp_kkt"_a, "dsp_torque_map"_a, "moving_mass_kg"_a, "rooted"_a);

  nb::class_<bipedctl::ActuationCore>(m, "ActuationCore")
    .def(
      "__init__",
      [](bipedctl::ActuationCore * self, std::vector<bipedctl::StanceMaps> stances,
         bool ankle_actuated, bool has_servo, const Matrix & servo_pitch_rows,
         const Vector & servo_kp, const Vector & servo_kd, const Vector & servo_weight,
         const std::vector<int> & servo_ankles, bool has_limits, const Vector & limits,
         bool has_layer, double effort_weight, double total_weight_N, double feasible_slack,
         double infeasible_slack_N, double rank_tolerance, double ankle_tolerance,
         double row_rank_tolerance) {
        new (self) bipedctl::ActuationCore(
          std::move(stances), ankle_actuated, has_servo, servo_pitch_rows, servo_kp, servo_kd,
          servo_weight, servo_ankles, has_limits, limits, has_layer, effort_weight,
          total_weight_N,
          {feasible_slack, infeasible_slack_N, rank_tolerance, ankle_tolerance,
           row_rank_tolerance});
      },
      "stances"_a, "ankle_actuated"_a, "has_servo"_a, "servo_pitch_rows"_a, "servo_kp"_a,
      "servo_kd"_a, "servo_weight"_a, "servo_ankles"_a, "has_limits"_a, "limits"_a,
      "has_layer"_a, "effort_weight"_a, "total_weight_N"_a, "feasible_slack"_a,
      "infeasible_slack_N"_a, "rank_tolerance"_a, "ankle_tolerance"_a, "row_rank_tolerance"_a)
    .def(
      "add_plan",
      [](bipedctl::ActuationCore & self, bool ssp, int stance, const std::vector<int> & free,
         const Matrix & coefficients, const Vector & constants, const Matrix & moment_rows,
         const Vector & moment_offsets, const Vector & upper, const Matrix & bounds_C,
         const Vector & bounds_b) {
        if (stance != 0 && stance != 1)
          throw nb::value_error(("stance is " + std::to_string(stance) + ", expected 0 or 1").c_str());
        bipedctl::LayerPlan plan{free,  coefficients, constants, moment_rows, moment_offsets,
                                 upper, bounds_C,     bounds_b,  ssp,         stance};
        return self.add_plan(plan);
      },
      "ssp"_a, "stance"_a, "free"_a, "coefficients"_a, "constants"_a, "moment_rows"_a,
      "moment_offsets"_a, "upper"_a, "bounds_C"_a, "bounds_b"_a)
    .def(
      "actuate",
      [](bipedctl::ActuationCore & self, bool ssp, int stance, int plan_id,
         const Eigen::Ref<const Matrix> & D, const Eigen::Ref<const Vector> & h,
         const Eigen::Ref<const Matrix> & J, const Eigen::Ref<const Vector> & drift,
         const Eigen::Ref<const Vector> & theta, const Eigen::Ref<const Vector> & dtheta,
         const Eigen::Ref<const Vector> & T_theta, const Eigen::Ref<const Vector> & q,
         const Eigen::Ref<const Vector> & v) {
        if (stance != 0 && stance != 1)
          throw nb::value_error(("stance is " + std::to_string(stance) + ", expected 0 or 1").c_str());
        if (self.takes_plans() && (plan_id < 0 || plan_id >= static_cast<int>(self.plans())))
          throw nb::value_error(
            ("plan_id is " + std::to_string(plan_id) + ", expected an id add_plan returned")
              .c_str());
        expect_shape("D", D, 5, 5);
        expect_size("h", h, 5);
        expect_shape("J", J, 2, 5);
        expect_size("drift", drift, 2);
        expect_size("theta", theta, 5);
        expect_size("dtheta", dtheta, 5);
        expect_size("T_theta", T_theta, 5);
        if (self.reads_state())  // only the foot servo reads q and v
        {
          expect_size("q", q, self.state_size());
          expect_size("v", v, self.state_size());
        }
        auto r = self.actuate(ssp, stance, plan_id, D, h, J, drift, theta, dtheta, T_theta, q, v);
        if (r.defer)
          return nb::make_tuple(nb::none(), nb::none(), 0, -1, 0.0);
        return nb::make_tuple(out(r.u_command), out(r.u), r.status, r.binding, r.violation);
      },
      "ssp"_a, "stance"_a, "plan_id"_a, "D"_a, "h"_a, "J"_a, "drift"_a, "theta"_a, "dtheta"_a,
      "T_theta"_a, "q"_a, "v"_a);

  m.def(
    "write_row",
    [](nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu> rows, std::size_t n,
       nb::list parts) {
      if (n >= rows.shape(0))
        throw nb::value_error(
          ("n is " + std::to_string(n) + ", expected a row of the log's "
           + std::to_string(rows.shape(0)))
            .c_str());
      double * row = rows.data() + n * rows.shape(1);
      std::size_t at = 0;
      const std::size_t width = rows.shape(1);
      for (nb::handle part : parts)
      {
        PyArrayObject * array = reinterpret_cast<PyArrayObject *>(
          PyArray_FROMANY(part.ptr(), NPY_DOUBLE, 0, 0, NPY_ARRAY_CARRAY_RO | NPY_ARRAY_FORCECAST));
        if (!array)
          throw nb::python_error();
        const std::size_t size = static_cast<std::size_t>(PyArray_SIZE(array));
        if (at + size > width)
        {
          Py_DECREF(array);
          throw nb::value_error("the row's parts are wider than the log");
        }
        std::memcpy(row + at, PyArray_DATA(array), size * sizeof(double));
        at += size;
        Py_DECREF(array);
      }
      if (at != width)
        throw nb::value_error("the row's parts do not fill the log's width");
    },
    "rows"_a, "n"_a, "parts"_a,
    "Log.record's np.concatenate(parts, out=rows[n]): the parts as float64, one after another.");

  m.def(
    "solve_qp",
    [](const Eigen::MatrixXd & G, const Eigen::VectorXd & a, const Eigen::MatrixXd & C,
       const Eigen::VectorXd & b) {
      expect_shape("G", G, G.rows(), G.rows());
      expect_size("a", a, G.rows());
      expect_shape("C", C, G.rows(), C.cols());
      expect_size("b", b, C.cols());
      Eigen::VectorXd x, multipliers;
      static const char * const names[] = {
        "solved", "inconsistent", "not positive definite", "not terminated"};
      const auto status = bipedctl::solve_qp(G, a, C, b, x, multipliers);
      return nb::make_tuple(names[static_cast<int>(status)], out(x), out(multipliers));
    },
    "G"_a, "a"_a, "C"_a, "b"_a,
    "quadprog's solve_qp(G, a, C, b) by the same dual method: (status, x, multipliers), the"
    " status \"solved\", \"inconsistent\", \"not positive definite\" (quadprog's two"
    " ValueErrors) or \"not terminated\".");

  nb::class_<bipedctl::VirtualConstraints>(m, "VirtualConstraints")
    .def(
      "__init__",
      [](bipedctl::VirtualConstraints * self, const bipedctl::RowMatrix & output_matrix,
         const Vector & phase_weights, double theta_plus_rad, double phase_span_rad,
         const bipedctl::RowMatrix & alpha) {
        const Eigen::Index n = output_matrix.cols();
        expect_size("phase_weights", phase_weights, n);
        if (alpha.rows() != output_matrix.rows() || alpha.cols() < 4)
          throw nb::value_error(
            ("alpha has shape " + shape_text(alpha.rows(), alpha.cols()) + ", expected ("
             + std::to_string(output_matrix.rows()) + ", M + 1 >= 4)")
              .c_str());
        new (self) bipedctl::VirtualConstraints(
          output_matrix, phase_weights, theta_plus_rad, phase_span_rad, alpha);
      },
      "output_matrix"_a, "phase_weights"_a, "theta_plus_rad"_a, "phase_span_rad"_a, "alpha"_a)
    .def(
      "torque",
      [](const bipedctl::VirtualConstraints & self,
         const Eigen::Ref<const bipedctl::RowMatrix> & actuated,
         const Eigen::Ref<const Vector> & theta, const Eigen::Ref<const Vector> & dtheta,
         const Eigen::Ref<const bipedctl::RowMatrix> & D, const Eigen::Ref<const Vector> & h,
         double kp_per_s2, double kd_per_s) {
        const Eigen::Index n = theta.size(), outputs = self.outputs();
        expect_size("dtheta", dtheta, n);
        expect_size("h", h, n);
        expect_shape("D", D, n, n);
        expect_shape("actuated", actuated, n, outputs);
        const bipedctl::HzdTorque r = self.torque(actuated, theta, dtheta, D, h, kp_per_s2,
                                                  kd_per_s);
        return nb::make_tuple(out(r.torque), out(r.y), out(r.dy), r.condition, r.s);
      },
      "actuated"_a, "theta"_a, "dtheta"_a, "D"_a, "h"_a, "kp_per_s2"_a, "kd_per_s"_a,
      "hzd_torque of bipedctl.hzd.output_linearization at one state: (Tθ, y, ẏ, cond(A), s).");

  nb::class_<bipedctl::LawTwin>(m, "LawTwin")
    .def(
      "internals",
      [](const bipedctl::LawTwin & self) {
        Vector values(self.internals_size());
        self.write_internals(values.data());
        return out(values);
      },
      "The last kept sample's internals, flat, in the Python law's order.");

  // A twin's test entry: Tθ at one sample, kept at once (None where the Python law answers).
  auto twin_compute = [](bipedctl::LawTwin & self, bool ssp, const Vector & theta,
                         const Vector & dtheta, const Vector & theta_d, const Vector & dtheta_d,
                         const Vector & ddtheta_d, const Matrix & D, const Vector & h,
                         const Matrix & J, const Vector & drift, double dt_s) -> nb::object {
    for (const auto & [name, value] :
         {std::pair{"theta", &theta}, std::pair{"dtheta", &dtheta}, std::pair{"theta_d", &theta_d},
          std::pair{"dtheta_d", &dtheta_d}, std::pair{"ddtheta_d", &ddtheta_d},
          std::pair{"h", &h}})
      expect_size(name, *value, 5);
    expect_shape("D", D, 5, 5);
    expect_shape("J", J, 2, 5);
    expect_size("drift", drift, 2);
    bipedctl::RootedModel::Reduced model;
    model.D = D;
    model.h = h;
    model.swing_foot_jacobian = J;
    model.swing_foot_drift = drift;
    Vector torque;
    if (!self.compute(ssp, theta, dtheta, theta_d, dtheta_d, ddtheta_d, model, dt_s, torque))
      return nb::none();
    self.commit();
    return out(torque);
  };

  nb::class_<bipedctl::AnftsmTwin, bipedctl::LawTwin>(m, "AnftsmTwin")
    .def(
      "__init__",
      [](bipedctl::AnftsmTwin * self, const std::vector<double> & ssp_surface,
         const std::vector<double> & dsp_surface, const Vector & w_ssp, const Vector & w_dsp,
         const Vector & xi_ssp, const Vector & xi_dsp, const Vector & eps_ssp,
         const Vector & eps_dsp, double boundary_layer, bool shared_estimates) {
        for (const auto & [name, value, size] :
             {std::tuple{"w_ssp", &w_ssp, 5}, std::tuple{"w_dsp", &w_dsp, 5},
              std::tuple{"xi_ssp", &xi_ssp, 5}, std::tuple{"xi_dsp", &xi_dsp, 5},
              std::tuple{"eps_ssp", &eps_ssp, 3}, std::tuple{"eps_dsp", &eps_dsp, 3}})
          expect_size(name, *value, size);
        new (self) bipedctl::AnftsmTwin(
          terminal_surface(ssp_surface), terminal_surface(dsp_surface), w_ssp, w_dsp, xi_ssp, xi_dsp, eps_ssp,
          eps_dsp, boundary_layer, shared_estimates);
      },
      "ssp_surface"_a, "dsp_surface"_a, "w_ssp"_a, "w_dsp"_a, "xi_ssp"_a, "xi_dsp"_a,
      "eps_ssp"_a, "eps_dsp"_a, "boundary_layer"_a, "shared_estimates"_a)
    .def(
      "load",
      [](bipedctl::AnftsmTwin & self, const Matrix & delta_hat_ssp, const Matrix & delta_hat_dsp,
         int pending_phase, const Matrix & pending_rate, const Vector & surface,
         const Vector & switching_gain, const Vector & equivalent, const Vector & auxiliary) {
        for (const auto & [name, value] :
             {std::pair{"delta_hat_ssp", &delta_hat_ssp}, std::pair{"delta_hat_dsp", &delta_hat_dsp},
              std::pair{"pending_rate", &pending_rate}})
          expect_shape(name, *value, 3, 5);
        for (const auto & [name, value] :
             {std::pair{"surface", &surface}, std::pair{"switching_gain", &switching_gain},
              std::pair{"equivalent", &equivalent}, std::pair{"auxiliary", &auxiliary}})
          expect_size(name, *value, 5);
        if (pending_phase < -1 || pending_phase > 1)
          throw nb::value_error("pending_phase is -1 (none), 0 (ssp) or 1 (dsp)");
        self.load(delta_hat_ssp, delta_hat_dsp, pending_phase, pending_rate, surface,
                  switching_gain, equivalent, auxiliary);
      },
      "delta_hat_ssp"_a, "delta_hat_dsp"_a, "pending_phase"_a, "pending_rate"_a, "surface"_a,
      "switching_gain"_a, "equivalent"_a, "auxiliary"_a)
    .def("compute", twin_compute, "ssp"_a, "theta"_a, "dtheta"_a, "theta_d"_a, "dtheta_d"_a,
         "ddtheta_d"_a, "D"_a, "h"_a, "J"_a, "drift"_a, "dt_s"_a,
         "Tθ at one sample (kept); None where the Python law answers.")
    .def(
      "state",
      [](const bipedctl::AnftsmTwin & self) {
        const auto & s = self.state();
        return nb::make_tuple(
          out(s.delta_hat[0]), out(s.delta_hat[1]), s.pending_phase, out(s.pending_rate),
          out(s.surface), out(s.switching_gain), out(s.equivalent), out(s.auxiliary));
      },
      "(δ̂_ssp, δ̂_dsp, pending phase, pending rate, S, K, T_eq, T_au) of the last sample kept.");

  nb::class_<bipedctl::CtcTwin, bipedctl::LawTwin>(m, "CtcTwin")
    .def(
      "__init__",
      [](bipedctl::CtcTwin * self, const Vector & kp_per_s2, const Vector & kd_per_s) {
        expect_size("kp_per_s2", kp_per_s2, 5);
        expect_size("kd_per_s", kd_per_s, 5);
        new (self) bipedctl::CtcTwin(kp_per_s2, kd_per_s);
      },
      "kp_per_s2"_a, "kd_per_s"_a)
    .def("compute", twin_compute, "ssp"_a, "theta"_a, "dtheta"_a, "theta_d"_a, "dtheta_d"_a,
         "ddtheta_d"_a, "D"_a, "h"_a, "J"_a, "drift"_a, "dt_s"_a = 0.0,
         "Tθ at one sample (kept); None where the Python law answers.");

  nb::class_<bipedctl::NftsmTwin, bipedctl::LawTwin>(m, "NftsmTwin")
    .def(
      "__init__",
      [](bipedctl::NftsmTwin * self, const std::vector<double> & ssp_surface,
         const std::vector<double> & dsp_surface, const Vector & w_ssp, const Vector & w_dsp,
         const Vector & k_ssp, const Vector & k_dsp, double boundary_layer) {
        for (const auto & [name, value] :
             {std::pair{"w_ssp", &w_ssp}, std::pair{"w_dsp", &w_dsp}, std::pair{"k_ssp", &k_ssp},
              std::pair{"k_dsp", &k_dsp}})
          expect_size(name, *value, 5);
        new (self) bipedctl::NftsmTwin(terminal_surface(ssp_surface), terminal_surface(dsp_surface), w_ssp, w_dsp,
                                       k_ssp, k_dsp, boundary_layer);
      },
      "ssp_surface"_a, "dsp_surface"_a, "w_ssp"_a, "w_dsp"_a, "k_ssp"_a, "k_dsp"_a,
      "boundary_layer"_a)
    .def("compute", twin_compute, "ssp"_a, "theta"_a, "dtheta"_a, "theta_d"_a, "dtheta_d"_a,
         "ddtheta_d"_a, "D"_a, "h"_a, "J"_a, "drift"_a, "dt_s"_a = 0.0,
         "Tθ at one sample (kept); None where the Python law answers.");

  nb::class_<bipedctl::SmcTwin, bipedctl::LawTwin>(m, "SmcTwin")
    .def(
      "__init__",
      [](bipedctl::SmcTwin * self, const Vector & lambda_per_s, const Vector & k_rad_per_s2,
         double boundary_layer) {
        expect_size("lambda_per_s", lambda_per_s, 5);
        expect_size("k_rad_per_s2", k_rad_per_s2, 5);
        if (!(boundary_layer > 0.0))
          throw nb::value_error("boundary_layer is a width > 0");
        new (self) bipedctl::SmcTwin(lambda_per_s, k_rad_per_s2, boundary_layer);
      },
      "lambda_per_s"_a, "k_rad_per_s2"_a, "boundary_layer"_a)
    .def("compute", twin_compute, "ssp"_a, "theta"_a, "dtheta"_a, "theta_d"_a, "dtheta_d"_a,
         "ddtheta_d"_a, "D"_a, "h"_a, "J"_a, "drift"_a, "dt_s"_a = 0.0,
         "Tθ at one sample (kept); None where the Python law answers.");

  nb::class_<bipedctl::Stretch>(m, "Stretch")
    .def(
      "__init__",
      [](bipedctl::Stretch * self, std::shared_ptr<bipedctl::ActuationCore> actuation,
         std::shared_ptr<bipedctl::RootedModel> left, std::shared_ptr<bipedctl::RootedModel> right,
         const Matrix & theta_of_q_left, const Vector & theta_offset_left,
         const Matrix & theta_of_q_right, const Vector & theta_offset_right,
         const Matrix & selection, double control_period_s, double plant_dt_s,
         double touchdown_force_N, double arm_height_m, double fall_hip_height_m,
         double fall_pitch_rad, double late_limit_s, double ssp_duration_s,
         double dsp_duration_s) {
        bipedctl::StretchSetup setup;
        setup.theta_of_q[0] = theta_of_q_left;
        setup.theta_of_q[1] = theta_of_q_right;
        setup.theta_offset[0] = theta_offset_left;
        setup.theta_offset[1] = theta_offset_right;
        setup.selection = selection;
        setup.control_period_s = control_period_s;
        setup.plant_dt_s = plant_dt_s;
        setup.touchdown_force_N = touchdown_force_N;
        setup.arm_height_m = arm_height_m;
        setup.fall_hip_height_m = fall_hip_height_m;
        setup.fall_pitch_rad = fall_pitch_rad;
        setup.late_limit_s = late_limit_s;
        setup.ssp_duration_s = ssp_duration_s;
        setup.dsp_duration_s = dsp_duration_s;
        new (self) bipedctl::Stretch(std::move(actuation), std::move(left), std::move(right), setup);
      },
      "actuation"_a, "left"_a, "right"_a, "theta_of_q_left"_a, "theta_offset_left"_a,
      "theta_of_q_right"_a, "theta_offset_right"_a, "selection"_a, "control_period_s"_a,
      "plant_dt_s"_a, "touchdown_force_N"_a, "arm_height_m"_a, "fall_hip_height_m"_a,
      "fall_pitch_rad"_a, "late_limit_s"_a, "ssp_duration_s"_a, "dsp_duration_s"_a)
    .def(
      "run",
      [](const bipedctl::Stretch & self, bipedctl::CoulombStepper & plant, bipedctl::LawTwin & law,
         bool ssp, int stance, double phase_start_s, double stance_anchor_z_m,
         double header_phase, double header_side, double header_step, const Vector & feet_down,
         const Matrix & moment_map, int first_sample, const Eigen::Ref<const Matrix> & ref_theta,
         const Eigen::Ref<const Matrix> & ref_dtheta, const Eigen::Ref<const Matrix> & ref_ddtheta,
         const Eigen::Ref<const Matrix> & ref_hip, const Eigen::Ref<const Matrix> & ref_foot,
         int plan_id, const std::vector<int> & binding_codes, long max_samples, double t_end_s,
         double quiet_until_s, long sample, double t_previous_s, const Vector & q,
         const Vector & v, const Matrix & landmarks, bool armed, int status, int binding_code,
         const Vector & window_N, const Matrix & foot_forces_N,
         nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu> rows,
         Eigen::Ref<Vector> q_out, Eigen::Ref<Vector> v_out, Eigen::Ref<Matrix> landmarks_out,
         Eigen::Ref<Vector> window_out, Eigen::Ref<Matrix> foot_forces_out,
         Eigen::Ref<Vector> scalars_out) {
        if (stance != 0 && stance != 1)
          throw nb::value_error("stance is 0 (left) or 1 (right)");
        expect_size("q", q, plant.nq());
        expect_size("v", v, plant.nv());
        expect_shape("landmarks", landmarks, 3, 2);
        expect_shape("foot_forces_N", foot_forces_N, 2, 2);
        expect_size("feet_down", feet_down, 2);
        expect_size("q_out", q_out, q.size());
        expect_size("v_out", v_out, v.size());
        expect_shape("landmarks_out", landmarks_out, 3, 2);
        expect_size("window_out", window_out, window_N.size());
        expect_shape("foot_forces_out", foot_forces_out, 2, 2);
        expect_size("scalars_out", scalars_out, 6);
        if (window_N.size() < 1)
          throw nb::value_error(
            "window_N has no sample: give the sensors' debounce window (at least one sample)");
        for (const auto * reference : {&ref_theta, &ref_dtheta, &ref_ddtheta})
          if (reference->cols() != 5 || reference->rows() != ref_theta.rows() || reference->rows() < 1)
            throw nb::value_error("the reference's θ, θ̇, θ̈ are N × 5 arrays of one N ≥ 1");
        if (ref_hip.rows() != ref_theta.rows() || ref_foot.rows() != ref_theta.rows()
            || ref_hip.cols() != 2 || ref_foot.cols() != 2)
          throw nb::value_error("the reference's hip and foot are N × 2 arrays");
        bipedctl::StretchPhase phase{ssp, stance, phase_start_s, stance_anchor_z_m, header_phase,
                                     header_side, header_step, feet_down, moment_map,
                                     first_sample};
        bipedctl::StretchState state{sample, t_previous_s, q, v, landmarks, armed, status,
                                     binding_code, window_N, foot_forces_N};
        Eigen::Map<Matrix> log(rows.data(), static_cast<Eigen::Index>(rows.shape(0)),
                               static_cast<Eigen::Index>(rows.shape(1)));
        const bipedctl::StretchEnd end = self.run(
          plant, law, phase, ref_theta, ref_dtheta, ref_ddtheta, ref_hip, ref_foot, plan_id,
          binding_codes, max_samples, t_end_s, quiet_until_s, state, log);
        // Into the caller's buffers: whatever Python raises once this returns (a Ctrl-C
        // that came during the stretch), what the stretch did can still be handed back.
        q_out = state.q;
        v_out = state.v;
        landmarks_out = state.landmarks;
        window_out = state.window_N;
        foot_forces_out = state.foot_forces_N;
        scalars_out << static_cast<double>(end), static_cast<double>(state.sample),
          state.t_previous_s, state.armed ? 1.0 : 0.0, static_cast<double>(state.status),
          static_cast<double>(state.binding_code);
      },
      "plant"_a, "law"_a, "ssp"_a, "stance"_a, "phase_start_s"_a, "stance_anchor_z_m"_a,
      "header_phase"_a, "header_side"_a, "header_step"_a, "feet_down"_a, "moment_map"_a,
      "first_sample"_a, "ref_theta"_a, "ref_dtheta"_a, "ref_ddtheta"_a, "ref_hip"_a,
      "ref_foot"_a, "plan_id"_a, "binding_codes"_a, "max_samples"_a, "t_end_s"_a,
      "quiet_until_s"_a, "sample"_a, "t_previous_s"_a, "q"_a, "v"_a, "landmarks"_a, "armed"_a,
      "status"_a, "binding_code"_a, "window_N"_a, "foot_forces_N"_a, "rows"_a, "q_out"_a,
      "v_out"_a, "landmarks_out"_a, "window_out"_a, "foot_forces_out"_a, "scalars_out"_a,
      "Quiet samples from this state, the state they end in written into the *_out buffers"
      " (scalars_out: end, sample, t_previous_s, armed, status, binding_code); end 0: the next"
      " sample is Python's, 1: max_samples run, 2: the last sample's step guards fire (Python"
      " applies them).");

  m.def(
    "terminal_sliding_torque",
    [](const Eigen::Ref<const Vector> & theta, const Eigen::Ref<const Vector> & theta_d,
       const Eigen::Ref<const Vector> & dtheta, const Eigen::Ref<const Vector> & dtheta_d,
       const Eigen::Ref<const Vector> & ddtheta_d, const Eigen::Ref<const Matrix> & D,
       const Eigen::Ref<const Vector> & bias, double alpha, double beta, double w1, double w2,
       double rate_floor, double error_floor, const Eigen::Ref<const Vector> & reaching_gain,
       const Eigen::Ref<const Vector> & switching_gain, double boundary_layer) {
      const Eigen::Index n = theta.size();
      expect_size("theta_d", theta_d, n);
      expect_size("dtheta", dtheta, n);
      expect_size("dtheta_d", dtheta_d, n);
      expect_size("ddtheta_d", ddtheta_d, n);
      expect_shape("D", D, n, n);
      expect_size("bias", bias, n);
      expect_size("reaching_gain", reaching_gain, n);
      expect_size("switching_gain", switching_gain, n);
      const bipedctl::SlidingTorque r = bipedctl::terminal_sliding_torque(
        theta, theta_d, dtheta, dtheta_d, ddtheta_d, D, bias,
        {alpha, beta, w1, w2, rate_floor, error_floor}, reaching_gain, switching_gain,
        boundary_layer);
      return nb::make_tuple(
        out(r.torque), out(r.surface), out(r.equivalent), out(r.auxiliary),
        out(r.adaptation_drive), r.overflow_joint);
    },
    "theta"_a, "theta_d"_a, "dtheta"_a, "dtheta_d"_a, "ddtheta_d"_a, "D"_a, "bias"_a, "alpha"_a,
    "beta"_a, "w1"_a, "w2"_a, "rate_floor"_a, "error_floor"_a, "reaching_gain"_a,
    "switching_gain"_a, "boundary_layer"_a,
    "terminal_sliding_torque of bipedctl.controllers.sliding: (Tθ, S, T_eq, T_au,"
    " |S| |ė|^(β−1), the first joint whose power overflowed or -1); boundary_layer ≤ 0: sign(S).");
}
