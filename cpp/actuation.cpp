// The actuation stage of actuation.hpp, each step the twin of its Python reference.
#include "actuation.hpp"

#include <cmath>
#include <limits>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "qp.hpp"

namespace bipedctl
{
  namespace
  {
    /// LAPACK gesv's answer (LU, partial pivoting); false for an exactly singular a.
    bool lu_solve(const Eigen::MatrixXd & a, const Eigen::MatrixXd & rhs, Eigen::MatrixXd & x)
    {
      Eigen::PartialPivLU<Eigen::MatrixXd> lu(a);
      const auto & packed = lu.matrixLU();
      for (Eigen::Index i = 0; i < packed.rows(); ++i)
        if (packed(i, i) == 0.0)
          return false;
      x = lu.solve(rhs);
      return true;
    }

    Eigen::MatrixXd columns(const Eigen::MatrixXd & matrix, const std::vector<int> & indices)
    {
      Eigen::MatrixXd result(matrix.rows(), static_cast<Eigen::Index>(indices.size()));
      for (std::size_t k = 0; k < indices.size(); ++k)
        result.col(static_cast<Eigen::Index>(k)) = matrix.col(indices[k]);
      return result;
    }

    Eigen::VectorXd entries(const Eigen::VectorXd & vector, const std::vector<int> & indices)
    {
      Eigen::VectorXd result(static_cast<Eigen::Index>(indices.size()));
      for (std::size_t k = 0; k < indices.size(); ++k)
        result[static_cast<Eigen::Index>(k)] = vector[indices[k]];
      return result;
    }

    /// The index of the first largest entry (np.argmax).
    Eigen::Index argmax(const Eigen::VectorXd & values)
    {
      Eigen::Index best = 0;
      for (Eigen::Index i = 1; i < values.size(); ++i)
        if (values[i] > values[best])
          best = i;
      return best;
    }
  } // namespace

  ActuationCore::ActuationCore(
    std::vector<StanceMaps> stances,
    bool ankle_actuated,
    bool has_servo,
    const Matrix & servo_pitch_rows,
    const Vector & servo_kp,
    const Vector & servo_kd,
    const Vector & servo_weight,
    const std::vector<int> & servo_ankles,
    bool has_limits,
    const Vector & limits,
    bool has_layer,
    double effort_weight,
    double total_weight_N,
    const ActuationTolerances & tolerances)
  : stances_(std::move(stances))
  , ankle_actuated_(ankle_actuated)
  , has_servo_(has_servo)
  , servo_pitch_rows_(servo_pitch_rows)
  , servo_kp_(servo_kp)
  , servo_kd_(servo_kd)
  , servo_weight_(servo_weight)
  , servo_ankles_(servo_ankles)
  , has_limits_(has_limits)
  , limits_(limits)
  , has_layer_(has_layer)
  , effort_weight_(effort_weight)
  , total_weight_N_(total_weight_N)
  , tolerances_(tolerances)
  {
  }

  int ActuationCore::add_plan(const LayerPlan & plan)
  {
    const StanceMaps & maps = stances_[static_cast<std::size_t>(plan.stance)];
    const Eigen::MatrixXd B = maps.B;
    const Eigen::MatrixXd actuation = columns(B, plan.free);
    Matrix kkt = Matrix::Zero(7, 7);
    kkt.topLeftCorner(5, 5) = actuation * actuation.transpose();
    Matrix torque_map = Matrix::Zero(B.cols(), 5);
    for (std::size_t k = 0; k < plan.free.size(); ++k)
      torque_map.row(plan.free[k]) = actuation.col(static_cast<Eigen::Index>(k)).transpose();
    plans_.push_back(plan);
    plan_kkt_.push_back(kkt);
    plan_torque_map_.push_back(torque_map);
    return static_cast<int>(plans_.size()) - 1;
  }

  bool ActuationCore::single_support(
    const StanceMaps & maps, const Vector & T, double swing_ankle, Vector & u) const
  {
    if (swing_ankle != 0.0)
    {
      u = maps.ssp_torque_map * (T - maps.ssp_swing_column * swing_ankle);
      u[maps.swing_ankle] = swing_ankle;
    }
    else
      u = maps.ssp_torque_map * T;
    if (ankle_actuated_)
      return true;
    if (
      std::abs(u[maps.stance_ankle])
      > tolerances_.ankle * std::max(1.0, T.cwiseAbs().maxCoeff()))
      return false;  // the Python path raises ActuationError
    u[maps.stance_ankle] = 0.0;
    return true;
  }

  bool ActuationCore::double_support(
    const Matrix & kkt_base,
    const Matrix & torque_map,
    const Matrix & J,
    const Vector & target,
    Vector & u) const
  {
    const double xx = J.row(0).dot(J.row(0)), xz = J.row(0).dot(J.row(1)),
                 zz = J.row(1).dot(J.row(1));
    const double floor = tolerances_.row_rank * xx * zz;
    if (!(xx * zz - xz * xz > floor && floor > 0.0))
      return false;  // degenerate J: the Python path's null-space allocation
    Eigen::MatrixXd kkt = kkt_base;
    kkt.topRightCorner(5, 2) = J.transpose();
    kkt.bottomLeftCorner(2, 5) = J;
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(7, 1);
    rhs.topRows(5) = target;
    Eigen::MatrixXd solution;
    if (!lu_solve(kkt, rhs, solution))
      return false;
    u = torque_map * solution.topRows(5);
    return true;
  }

  Actuated ActuationCore::actuate(
    bool ssp,
    int stance,
    int plan_id,
    const Eigen::Ref<const Matrix> & D,
    const Eigen::Ref<const Vector> & h,
    const Eigen::Ref<const Matrix> & swing_foot_jacobian,
    const Eigen::Ref<const Vector> & swing_foot_drift,
    const Eigen::Ref<const Vector> & theta,
    const Eigen::Ref<const Vector> & dtheta,
    const Eigen::Ref<const Vector> & T_theta,
    const Eigen::Ref<const Vector> & q,
    const Eigen::Ref<const Vector> & v)
  {
    const StanceMaps & maps = stances_[static_cast<std::size_t>(stance)];
    const int swing = 1 - stance;
    const Vector T = T_theta;
    double swing_ankle = 0.0;
    Vector u_fixed = Vector::Zero(maps.B.cols());
    if (has_servo_ && ssp)
    {
      const double pitch = servo_pitch_rows_.row(swing).dot(q);
      const double rate = servo_pitch_rows_.row(swing).dot(v);
      swing_ankle = servo_kp_[swing] * pitch + servo_kd_[swing] * rate + servo_weight_[swing];
      u_fixed[servo_ankles_[static_cast<std::size_t>(swing)]] = swing_ankle;
    }
    Actuated result;
    if (has_layer_)
      result = layer(
        plans_[static_cast<std::size_t>(plan_id)], maps, D, h, swing_foot_jacobian,
        swing_foot_drift, theta, dtheta, T, u_fixed);
    else if (!ssp)
    {
      if (!double_support(maps.dsp_kkt, maps.dsp_torque_map, swing_foot_jacobian, T, result.u_command))
        result.defer = 1;
    }
    else if (!single_support(maps, T, swing_ankle, result.u_command))
      result.defer = 1;
    if (result.defer)
      return result;
    if (!result.u_command.allFinite())
    {
      result.defer = 1;  // the Python path names the overflow
      return result;
    }
    result.u = has_limits_ ? Vector(result.u_command.cwiseMax(-limits_).cwiseMin(limits_))
                           : result.u_command;
    return result;
  }

  Actuated ActuationCore::layer(
    const LayerPlan & plan,
    const StanceMaps & maps,
    const Matrix & D_in,
    const Vector & h,
    const Matrix & J,
    const Vector & drift,
    const Vector & theta,
    const Vector & dtheta,
    const Vector & T,
    const Vector & u_fixed)
  {
    Actuated result;
    const std::size_t plan_index = static_cast<std::size_t>(&plan - plans_.data());
    const Eigen::MatrixXd D = D_in;
    const Eigen::MatrixXd B = maps.B;
    const auto n = static_cast<Eigen::Index>(plan.free.size());
    // -- the affine maps (_affine_problem) --
    const Eigen::MatrixXd B_free = columns(B, plan.free);
    const Eigen::VectorXd base = B * u_fixed - h;
    Eigen::MatrixXd G, front;
    Eigen::VectorXd g0, commanded, front0;
    Eigen::MatrixXd solution;
    if (plan.ssp)
    {
      Eigen::MatrixXd rhs(5, n + 2);
      rhs.leftCols(n) = B_free;
      rhs.col(n) = base;
      rhs.col(n + 1) = T - h;
      if (!lu_solve(D, rhs, solution))
      {
        result.defer = 1;  // a singular D: the Python path raises LinAlgError
        return result;
      }
      G = solution.leftCols(n);
      g0 = solution.col(n);
      commanded = solution.col(n + 1);
      front = Eigen::MatrixXd::Zero(2, n);
      front0 = Eigen::VectorXd::Zero(2);
    }
    else
    {
      Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(7, 7);
      kkt.topLeftCorner(5, 5) = D;
      kkt.topRightCorner(5, 2) = -J.transpose();
      kkt.bottomLeftCorner(2, 5) = J;
      Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(7, n + 2);
      rhs.topLeftCorner(5, n) = B_free;
      rhs.block(0, n, 5, 1) = base;
      rhs.block(0, n + 1, 5, 1) = T - h;
      rhs.block(5, n, 2, 1) = -drift;
      rhs.block(5, n + 1, 2, 1) = -drift;
      if (!lu_solve(kkt, rhs, solution))
      {
        result.defer = 1;  // a singular KKT matrix: the Python path raises LinAlgError
        return result;
      }
      G = solution.topLeftCorner(5, n);
      g0 = solution.block(0, n, 5, 1);
      commanded = solution.block(0, n + 1, 5, 1);
      front = solution.bottomLeftCorner(2, n);
      front0 = solution.block(5, n, 2, 1);
    }
    const RootedModel::CenterOfMass com = maps.rooted->center_of_mass(theta, dtheta);
    const Eigen::MatrixXd com_jacobian = com.jacobian;
    const double mass = maps.moving_mass_kg;
    const Eigen::MatrixXd stance_force = mass * (com_jacobian * G) - front;
    Eigen::VectorXd stance0 = mass * (com_jacobian * g0 + com.drift);
    stance0[1] += total_weight_N_;
    stance0 -= front0;
    // -- every foot's (F_x, F_z, M) (_stacked) and the contact rows C x ≥ b --
    const Eigen::Index feet = plan.ssp ? 1 : 2;
    Eigen::MatrixXd quantities(3 * feet, n);
    Eigen::VectorXd offsets(3 * feet);
    quantities.topRows(2) = stance_force;
    quantities.row(2) = plan.moment_rows.row(0);
    offsets.head(2) = stance0;
    offsets[2] = plan.moment_offsets[0];
    if (!plan.ssp)
    {
      quantities.middleRows(3, 2) = front;
      quantities.row(5) = plan.moment_rows.row(1);
      offsets.segment(3, 2) = front0;
      offsets[5] = plan.moment_offsets[1];
    }
    const Eigen::MatrixXd coefficients = plan.coefficients;
    const Eigen::MatrixXd C = coefficients * quantities;
    const Eigen::VectorXd b = plan.constants - coefficients * offsets;
    const Eigen::MatrixXd bounds_C = plan.bounds_C;
    const Eigen::Index m = C.rows();
    Eigen::MatrixXd all_C(m + 2 * n, n);
    all_C.topRows(m) = C;
    all_C.bottomRows(2 * n) = bounds_C;
    Eigen::VectorXd all_b(m + 2 * n);
    all_b.head(m) = b;
    all_b.tail(2 * n) = plan.bounds_b;
    // -- the torques with exactly Tθ's motion (_exact) --
    Vector exact;
    if (plan.ssp)
    {
      if (!single_support(maps, T, u_fixed[maps.swing_ankle], exact))
      {
        result.defer = 1;
        return result;
      }
    }
    else
    {
      const Vector target = T - B * u_fixed;
      if (!double_support(plan_kkt_[plan_index], plan_torque_map_[plan_index], J, target, exact))
      {
        result.defer = 1;
        return result;
      }
      exact += u_fixed;
    }
    Eigen::VectorXd x = entries(exact, plan.free);
    if (
      (C * x - b).minCoeff() >= -tolerances_.feasible_slack
      && (plan.upper - x.cwiseAbs()).minCoeff() >= 0.0)
    {
      result.u_command = exact;
      return result;
    }
    // -- the same motion, another split (_same_motion) --
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(G, Eigen::ComputeFullV);
    const Eigen::VectorXd singular = svd.singularValues();
    Eigen::Index rank = 0;
    for (Eigen::Index i = 0; i < singular.size(); ++i)
      if (singular[i] > tolerances_.rank * singular.maxCoeff())
        ++rank;
    if (n - rank > 0)
    {
      const Eigen::MatrixXd null = svd.matrixV().rightCols(n - rank);
      const Eigen::Index k = n - rank;
      const Eigen::MatrixXd rows = all_C * null;
      const Eigen::VectorXd bounds = all_b - all_C * x;
      Eigen::VectorXd z, unused;
      const QpStatus split = solve_qp(
        Eigen::MatrixXd::Identity(k, k), -(null.transpose() * x), rows.transpose(), bounds, z,
        unused);
      if (split == QpStatus::not_terminated)
      {
        result.defer = 1;
        return result;
      }
      if (split == QpStatus::solved)
      {
        const Eigen::VectorXd moved = x + null * z;
        for (Eigen::Index i = 0; i < n; ++i)
          exact[plan.free[static_cast<std::size_t>(i)]] = moved[i];
        result.u_command = exact;
        return result;
      }
    }
    // -- the QP (_solve) --
    const Eigen::MatrixXd GtD = G.transpose() * D;
    Eigen::MatrixXd hessian = GtD * G;
    const double scale = std::max(hessian.trace() / static_cast<double>(n), 1e-12);
    hessian = 0.5 * (hessian + hessian.transpose()).eval();
    hessian += effort_weight_ * scale * Eigen::MatrixXd::Identity(n, n);
    const Eigen::VectorXd linear = -(GtD * (g0 - commanded));
    Vector u = u_fixed;
    Eigen::VectorXd multipliers;
    const QpStatus solved = solve_qp(hessian, linear, all_C.transpose(), all_b, x, multipliers);
    if (solved == QpStatus::not_terminated)
    {
      result.defer = 1;
      return result;
    }
    if (solved == QpStatus::solved)
    {
      result.status = 1;
      result.binding = multipliers.maxCoeff() > 0.0 ? static_cast<int>(argmax(multipliers)) : -1;
    }
    else
    {  // quadprog's ValueError, either kind
      // -- the least violation (_least_violation) --
      const double delta =
        1e-8 * std::max(C.cwiseProduct(C).colwise().sum().mean(), 1e-12);
      Eigen::MatrixXd rows = Eigen::MatrixXd::Zero(2 * m + 2 * n, n + m);
      rows.topLeftCorner(m, n) = C;
      rows.block(0, n, m, m).setIdentity();
      rows.block(m, n, m, m).setIdentity();
      rows.bottomLeftCorner(2 * n, n) = bounds_C;
      Eigen::VectorXd bounds = Eigen::VectorXd::Zero(2 * m + 2 * n);
      bounds.head(m) = b;
      bounds.tail(2 * n) = plan.bounds_b;
      Eigen::VectorXd weights(n + m);
      weights.head(n).setConstant(delta);
      weights.tail(m).setOnes();
      Eigen::VectorXd relaxation, unused;
      if (
        solve_qp(
          Eigen::MatrixXd(weights.asDiagonal()), Eigen::VectorXd::Zero(n + m), rows.transpose(),
          bounds, relaxation, unused)
        != QpStatus::solved)
      {
        result.defer = 1;  // the Python path raises (or answers where this did not terminate)
        return result;
      }
      x = relaxation.head(n);
      const Eigen::VectorXd slack = relaxation.tail(m);
      const Eigen::VectorXd relaxed =
        b - slack - 1e-9 * (Eigen::VectorXd::Ones(m) + b.cwiseAbs());
      Eigen::VectorXd relaxed_all = all_b;
      relaxed_all.head(m) = relaxed;
      Eigen::VectorXd closest;
      const QpStatus nearest =
        solve_qp(hessian, linear, all_C.transpose(), relaxed_all, closest, unused);
      if (nearest == QpStatus::not_terminated)
      {
        result.defer = 1;
        return result;
      }
      if (nearest == QpStatus::solved)
        x = closest;  // else tight to rounding: step 1's torques
      const Eigen::VectorXd violation = (b - C * x).cwiseMax(0.0);
      const Eigen::Index worst = argmax(violation);
      result.binding = static_cast<int>(worst);
      result.violation = violation[worst];
      result.status = result.violation > tolerances_.infeasible_slack_N ? 2 : 1;
    }
    for (Eigen::Index i = 0; i < n; ++i)
      u[plan.free[static_cast<std::size_t>(i)]] = x[i];
    result.u_command = u;
    return result;
  }
} // namespace bipedctl
