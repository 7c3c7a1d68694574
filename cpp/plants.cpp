// The plants' time steps and the reduced model (plants.hpp), each mirroring its Python reference.
#include "plants.hpp"

#include <algorithm>
#include <sstream>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/serialization/model.hpp>

namespace bipedctl
{
  namespace
  {
    /// Copy M's upper triangle into its lower one, as the Python bindings of crba do.
    void symmetrize(Eigen::MatrixXd & M)
    {
      M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
    }
  } // namespace

  Model model_from_text(const std::string & text)
  {
    Model model;
    model.loadFromString(text);
    return model;
  }

  pinocchio::SE3 se3_from(const Eigen::Ref<const Matrix4> & homogeneous)
  {
    return pinocchio::SE3(
      Eigen::Matrix3d(homogeneous.topLeftCorner<3, 3>()),
      Eigen::Vector3d(homogeneous.topRightCorner<3, 1>()));
  }

  // -- landmarks --------------------------------------------------------------------------

  Landmarks::Landmarks(const std::string & model_text, const std::vector<int> & frames)
  : model_(model_from_text(model_text))
  , data_(model_)
  , frames_(frames)
  {
  }

  Matrix Landmarks::at(const Eigen::Ref<const Vector> & q)
  {
    pinocchio::forwardKinematics(model_, data_, q);
    Matrix result(frames_.size(), 2);
    for (std::size_t k = 0; k < frames_.size(); ++k)
    {
      const auto & translation =
        pinocchio::updateFramePlacement(model_, data_, static_cast<pinocchio::FrameIndex>(frames_[k]))
          .translation();
      result(k, 0) = translation[0];
      result(k, 1) = translation[2];
    }
    return result;
  }

  // -- frictional ---------------------------------------------------------------------------

  CoulombStepper::CoulombStepper(
    const std::string & model_text,
    const std::vector<int> & joints,
    const Matrix & local_points,
    double friction_coefficient,
    double tolerance_Ns,
    int max_iterations,
    double damping,
    double slip_speed_mps,
    double loaded_tolerances)
  : model_(model_from_text(model_text))
  , data_(model_)
  , solver_(3 * joints.size())
  , tolerance_(tolerance_Ns)
  , damping_(damping)
  , slip_speed_(slip_speed_mps)
  , loaded_tolerances_(loaded_tolerances)
  , landmark_data_(model_)
  {
    const long P = static_cast<long>(joints.size());
    for (long k = 0; k < P; ++k)
    {
      // Ground first: the constraint frame is the world's, its z axis the normal.
      pinocchio::SE3 placement(
        Eigen::Matrix3d::Identity(), Eigen::Vector3d(local_points.row(k).transpose()));
      pinocchio::PointContactConstraintModel contact(
        model_, 0, pinocchio::SE3::Identity(), static_cast<pinocchio::JointIndex>(joints[k]),
        placement);
      contact.setFriction(friction_coefficient);
      pinocchio::ConstraintModel constraint(contact);
      models_.push_back(constraint);
      datas_.push_back(constraint.createData());
    }
    cholesky_ = std::make_unique<pinocchio::ConstraintCholeskyDecomposition>(
      model_, data_, models_, datas_);
    settings_.solve_ncp = true;
    settings_.admm_update_rule = pinocchio::ADMMUpdateRule::SPECTRAL;
    settings_.max_iterations = static_cast<std::size_t>(max_iterations);
    settings_.absolute_feasibility_tol = tolerance_Ns;
    settings_.absolute_complementarity_tol = tolerance_Ns;
    settings_.relative_feasibility_tol = 0.0;
    settings_.relative_complementarity_tol = 0.0;
    for (long k = 0; k < P;)
    {
      long end = k;
      while (end < P && joints[end] == joints[k])
        ++end;
      group_joint_.push_back(joints[k]);
      group_start_.push_back(static_cast<int>(k));
      group_size_.push_back(static_cast<int>(end - k));
      k = end;
    }
    local_ = Matrix::Ones(P, 4);
    local_.leftCols(3) = local_points;
    positions_ = Matrix::Zero(P, 4);
    placements_.assign(group_joint_.size(), Matrix4::Identity());
    impulses = Vector::Zero(3 * P);
    point_forces = Matrix::Zero(P, 2);
    point_status = Eigen::Matrix<std::int8_t, Eigen::Dynamic, 1>::Zero(P);
    heights = Vector::Zero(P);
    point_velocities = Vector::Zero(3 * P);
    free_velocity = Vector::Zero(model_.nv);
    group_moments = Vector::Zero(group_joint_.size());
  }

  std::pair<Vector, Vector> CoulombStepper::step(
    const Eigen::Ref<const Vector> & q,
    const Eigen::Ref<const Vector> & v,
    const Eigen::Ref<const Vector> & tau,
    double dt_s)
  {
    data_.M.setZero();
    pinocchio::crba(model_, data_, q, pinocchio::Convention::WORLD);
    symmetrize(data_.M);
    const Vector acceleration = pinocchio::aba(model_, data_, q, v, tau);
    const Vector v_free = v + dt_s * acceleration;
    for (std::size_t k = 0; k < models_.size(); ++k)
      models_[k].calc(model_, data_, datas_[k]);
    const long P = static_cast<long>(models_.size());
    for (std::size_t g = 0; g < group_joint_.size(); ++g)
    {
      const auto & oMi = data_.oMi[static_cast<std::size_t>(group_joint_[g])];
      Matrix4 placement = oMi.toHomogeneousMatrix();
      placements_[g] = placement;
      for (int r = group_start_[g]; r < group_start_[g] + group_size_[g]; ++r)
        positions_.row(r) = (placement * local_.row(r).transpose()).transpose();
    }
    heights = positions_.col(2);
    cholesky_->compute(model_, data_, models_, datas_, damping_);
    const Eigen::MatrixXd jacobian =
      pinocchio::getConstraintsJacobian(model_, data_, models_, datas_);
    Vector drift = jacobian * v_free;
    for (long k = 0; k < P; ++k)
      drift[3 * k + 2] += heights[k] / dt_s;
    result_.setConstraintImpulseGuess(impulses);
    auto delassus = cholesky_->getDelassusOperatorCholeskyExpression();
    converged = solver_.solve(delassus, drift, models_, datas_, settings_, result_);
    iterations = static_cast<int>(result_.iterations);
    ++steps;
    if (!converged)
    {
      ++unconverged_steps;
      worst_residual = std::max(
        {worst_residual, double(result_.primal_feasibility), double(result_.dual_feasibility),
         double(result_.complementarity)});
    }
    Vector next_impulses(3 * P);
    result_.retrieveConstraintImpulses(next_impulses);
    const Eigen::MatrixXd inverse_mass = cholesky_->getInverseMassMatrix();
    const Vector generalized = jacobian.transpose() * next_impulses;
    Vector v_next = v_free + inverse_mass * generalized;
    impulses = next_impulses;
    free_velocity = v_free;
    point_velocities = jacobian * v_next;
    const double loaded_Ns = loaded_tolerances_ * tolerance_;
    for (long k = 0; k < P; ++k)
    {
      point_forces(k, 0) = impulses[3 * k] / dt_s;
      point_forces(k, 1) = impulses[3 * k + 2] / dt_s;
      const bool loaded = impulses[3 * k + 2] > loaded_Ns;
      const bool sliding = std::abs(point_velocities[3 * k]) > slip_speed_;
      point_status[k] = static_cast<std::int8_t>(loaded ? 1 + (sliding ? 1 : 0) : 0);
    }
    for (std::size_t g = 0; g < group_joint_.size(); ++g)
    {
      double lever_z_fx = 0.0, lever_x_fz = 0.0;
      for (int r = group_start_[g]; r < group_start_[g] + group_size_[g]; ++r)
      {
        lever_z_fx += (positions_(r, 2) - placements_[g](2, 3)) * point_forces(r, 0);
        lever_x_fz += (positions_(r, 0) - placements_[g](0, 3)) * point_forces(r, 1);
      }
      group_moments[g] = lever_z_fx - lever_x_fz;
    }
    Vector q_next = q + dt_s * v_next;
    if (!landmark_frames_.empty())
    {
      foot_forces = foot_of_point_ * point_forces;
      foot_moments = sole_of_group_ * group_moments;
      pinocchio::forwardKinematics(model_, landmark_data_, q_next);
      landmarks = Matrix(landmark_frames_.size(), 2);
      for (std::size_t k = 0; k < landmark_frames_.size(); ++k)
      {
        const auto & translation =
          pinocchio::updateFramePlacement(
            model_, landmark_data_, static_cast<pinocchio::FrameIndex>(landmark_frames_[k]))
            .translation();
        landmarks(static_cast<Eigen::Index>(k), 0) = translation[0];
        landmarks(static_cast<Eigen::Index>(k), 1) = translation[2];
      }
    }
    return {q_next, v_next};
  }

  void CoulombStepper::report(
    const Matrix & foot_of_point, const Matrix & sole_of_group, const std::vector<int> & landmark_frames)
  {
    foot_of_point_ = foot_of_point;
    sole_of_group_ = sole_of_group;
    landmark_frames_ = landmark_frames;
    foot_forces = Matrix::Zero(2, 2);
    foot_moments = Vector::Zero(2);
    landmarks = Matrix::Zero(static_cast<Eigen::Index>(landmark_frames.size()), 2);
  }

  // -- ideal ----------------------------------------------------------------------------

  IdealStepper::IdealStepper(
    const std::string & model_text,
    double absolute_accuracy,
    double relative_accuracy,
    double mu,
    int max_iterations)
  : model_(model_from_text(model_text))
  , data_(model_)
  , proximal_(absolute_accuracy, relative_accuracy, mu, max_iterations)
  , points_(0)
  {
  }

  void IdealStepper::hold(
    const std::vector<bool> & flat,
    const std::vector<int> & joints,
    const std::vector<Matrix4> & placements,
    const std::vector<Matrix4> & anchors,
    double kp_per_s2,
    double kd_per_s,
    const Matrix & force_map,
    const Matrix & moment_map)
  {
    models_.clear();
    datas_.clear();
    const pinocchio::BaumgarteCorrectorParametersTpl<double> gains(kp_per_s2, kd_per_s);
    for (std::size_t k = 0; k < joints.size(); ++k)
    {
      pinocchio::RigidConstraintModel constraint(
        flat[k] ? pinocchio::CONTACT_6D : pinocchio::CONTACT_3D, model_,
        static_cast<pinocchio::JointIndex>(joints[k]), se3_from(placements[k]), 0,
        se3_from(anchors[k]), pinocchio::LOCAL_WORLD_ALIGNED);
      constraint.setBaumgarteCorrectorParameters(gains);
      models_.push_back(constraint);
      datas_.push_back(pinocchio::RigidConstraintData(constraint));
    }
    if (!models_.empty())
      pinocchio::initConstraintDynamics(model_, data_, models_, datas_);
    force_map_ = force_map;
    moment_map_ = moment_map;
    points_ = force_map.rows() / 2;
    point_forces = Matrix::Zero(points_, 2);
    foot_moments = Vector::Zero(2);
  }

  const Vector & IdealStepper::acceleration(const Vector & q, const Vector & v, const Vector & tau)
  {
    if (models_.empty())
      return pinocchio::aba(model_, data_, q, v, tau);
    return pinocchio::constraintDynamics(model_, data_, q, v, tau, models_, datas_, proximal_);
  }

  std::pair<Vector, Vector> IdealStepper::step(
    const Eigen::Ref<const Vector> & q_in,
    const Eigen::Ref<const Vector> & v_in,
    const Eigen::Ref<const Vector> & tau_in,
    double dt_s)
  {
    const Vector q = q_in, v = v_in, tau = tau_in;
    const double half = 0.5 * dt_s, full = dt_s;
    const double w_v[4] = {dt_s / 6.0 * 1.0, dt_s / 6.0 * 2.0, dt_s / 6.0 * 2.0, dt_s / 6.0 * 1.0};
    const double q_scale = dt_s * dt_s / 6.0;
    const Vector a1 = acceleration(q, v, tau);
    if (!models_.empty())
    {
      const Vector flat_forces = force_map_ * data_.lambda_c;
      for (long k = 0; k < points_; ++k)
      {
        point_forces(k, 0) = flat_forces[2 * k];
        point_forces(k, 1) = flat_forces[2 * k + 1];
      }
    }
    else
      point_forces.setZero();
    const Vector v2 = v + half * a1;
    const Vector a2 = acceleration(q + half * v, v2, tau);
    const Vector v3 = v + half * a2;
    const Vector a3 = acceleration(q + half * v2, v3, tau);
    const Vector a4 = acceleration(q + full * v3, v + full * a3, tau);
    // The Python plant's foot moments read λ after the step: the last stage's.
    if (!models_.empty())
      foot_moments = moment_map_ * data_.lambda_c;
    else
      foot_moments.setZero();
    Vector q_next(q.size()), v_next(v.size());
    for (long i = 0; i < q.size(); ++i)
    {
      const double q_sum = q_scale * a1[i] + q_scale * a2[i] + q_scale * a3[i];
      q_next[i] = q[i] + full * v[i] + q_sum;
      const double v_sum = w_v[0] * a1[i] + w_v[1] * a2[i] + w_v[2] * a3[i] + w_v[3] * a4[i];
      v_next[i] = v[i] + v_sum;
    }
    return {q_next, v_next};
  }

  // -- the reduced model ------------------------------------------------------------------

  RootedModel::RootedModel(
    const std::string & model_text,
    const Matrix & to_rooted,
    const Vector & rooted_offset,
    int swing_foot_frame)
  : model_(model_from_text(model_text))
  , data_(model_)
  , com_data_(model_)
  , L_(to_rooted)
  , LT_(to_rooted.transpose())
  , offset_(rooted_offset)
  , foot_(swing_foot_frame)
  {
  }

  RootedModel::Reduced RootedModel::evaluate(
    const Eigen::Ref<const Vector> & theta, const Eigen::Ref<const Vector> & dtheta)
  {
    const Vector q = L_ * theta - offset_;
    const Vector v = L_ * dtheta;
    pinocchio::computeAllTerms(model_, data_, q, v);
    symmetrize(data_.M);
    const auto frame = static_cast<pinocchio::FrameIndex>(foot_);
    Eigen::Matrix<double, 6, Eigen::Dynamic> jacobian = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, model_.nv);
    pinocchio::getFrameJacobian(model_, data_, frame, pinocchio::LOCAL_WORLD_ALIGNED, jacobian);
    Reduced reduced;
    const Matrix M = data_.M;
    reduced.D = LT_ * (M * L_);
    reduced.h = LT_ * data_.nle;
    const auto & position = pinocchio::updateFramePlacement(model_, data_, frame).translation();
    reduced.swing_foot_position = Vector(2);
    reduced.swing_foot_position << position[0], position[2];
    Matrix jacobian_xz(2, model_.nv);
    jacobian_xz.row(0) = jacobian.row(0);
    jacobian_xz.row(1) = jacobian.row(2);
    reduced.swing_foot_jacobian = jacobian_xz * L_;
    const pinocchio::Motion acceleration = pinocchio::getFrameClassicalAcceleration(
      model_, data_, frame, pinocchio::LOCAL_WORLD_ALIGNED);
    reduced.swing_foot_drift = Vector(2);
    reduced.swing_foot_drift << acceleration.linear()[0], acceleration.linear()[2];
    return reduced;
  }

  RootedModel::CenterOfMass RootedModel::center_of_mass(
    const Eigen::Ref<const Vector> & theta, const Eigen::Ref<const Vector> & dtheta)
  {
    const Vector q = L_ * theta - offset_;
    const Vector v = L_ * dtheta;
    pinocchio::centerOfMass(model_, com_data_, q, v, Vector::Zero(model_.nv));
    const auto & jacobian = pinocchio::jacobianCenterOfMass(model_, com_data_, q);
    CenterOfMass com;
    Matrix jacobian_xz(2, model_.nv);
    jacobian_xz.row(0) = jacobian.row(0);
    jacobian_xz.row(1) = jacobian.row(2);
    com.jacobian = jacobian_xz * L_;
    com.position = Vector(2);
    com.position << com_data_.com[0][0], com_data_.com[0][2];
    com.drift = Vector(2);
    com.drift << com_data_.acom[0][0], com_data_.acom[0][2];
    return com;
  }
} // namespace bipedctl
