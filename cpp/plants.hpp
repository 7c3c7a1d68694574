// The plants' time steps and the kinematics the closed loop reads at every sample, in C++.
//
// Each class is the compiled twin of a Python reference (named in its comment): the same
// Pinocchio calls on the same inputs, in the same order, so that the two agree to rounding
// (tests/test_compiled.py).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/algorithm/constraint-cholesky.hpp>
#include <pinocchio/algorithm/solvers/admm-solver.hpp>
#include <pinocchio/algorithm/contact-info.hpp>
#include <pinocchio/algorithm/proximal.hpp>
#include <pinocchio/constraints.hpp>

namespace bipedctl
{
  using Vector = Eigen::VectorXd;
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using Matrix4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
  using Model = pinocchio::Model;
  using Data = pinocchio::Data;

  /// A Pinocchio model from the text archive of ``pin.Model.saveToString()`` (bit-exact).
  Model model_from_text(const std::string & text);

  /// An SE3 from a 4×4 homogeneous matrix.
  pinocchio::SE3 se3_from(const Eigen::Ref<const Matrix4> & homogeneous);

  /// Plant.landmarks_m: world (x, z) of three frames after one forward-kinematics pass.
  class Landmarks
  {
  public:
    Landmarks(const std::string & model_text, const std::vector<int> & frames);
    /// Rows (frame), columns (x, z) [m].
    Matrix at(const Eigen::Ref<const Vector> & q);

    /// The model's configuration size (for the bindings' shape checks).
    Eigen::Index nq() const { return model_.nq; }

  private:
    Model model_;
    Data data_;
    std::vector<int> frames_;
  };

  /// bipedctl.plant.frictional.CoulombContacts.step: one Moreau–Jean step with Pinocchio's
  /// ADMM solver of the Coulomb problem at every contact point.
  class CoulombStepper
  {
  public:
    CoulombStepper(
      const std::string & model_text,
      const std::vector<int> & joints,
      const Matrix & local_points,  // P × 3: each point in its joint's frame
      double friction_coefficient,
      double tolerance_Ns,
      int max_iterations,
      double damping,
      double slip_speed_mps,
      double loaded_tolerances);  // a point is loaded above this many tolerance_Ns

    /// (q⁺, v⁺) after dt_s with τ held; the point data below describe the step.
    std::pair<Vector, Vector> step(
      const Eigen::Ref<const Vector> & q,
      const Eigen::Ref<const Vector> & v,
      const Eigen::Ref<const Vector> & tau,
      double dt_s);

    Vector impulses;          // x, y, z per point [N·s] (the next step's warm start)
    Matrix point_forces;      // P × 2: (x, z) of λ/dt [N]
    Eigen::Matrix<std::int8_t, Eigen::Dynamic, 1> point_status;
    Vector heights;           // each point's height at the step's start [m]
    Vector point_velocities;  // J v⁺ [m/s]
    Vector free_velocity;     // v* [m/s, rad/s]
    Vector group_moments;     // per joint carrying points: Σ (r − r_joint) × f, y [N·m]
    Matrix foot_forces;       // 2 × 2: Σ over each foot's points (Plant.foot_forces_N) [N]
    Vector foot_moments;      // each sole's moment about its ankle (foot_moments_Nm) [N·m]
    Matrix landmarks;         // 3 × 2 at q⁺ (Plant.landmarks_m) [m]

    /// What the plant reports of the last step besides the point data: the sums over each
    /// foot's points (``foot_of_point``, 2 × P), the soles' moments (``sole_of_group``,
    /// 2 × groups) and the landmarks at q⁺ (``landmark_frames``).
    void report(const Matrix & foot_of_point, const Matrix & sole_of_group, const std::vector<int> & landmark_frames);
    int iterations = 0;
    bool converged = true;
    long steps = 0;
    long unconverged_steps = 0;
    double worst_residual = 0.0;

    /// The model's configuration and velocity sizes (for the bindings' shape checks).
    Eigen::Index nq() const { return model_.nq; }
    Eigen::Index nv() const { return model_.nv; }

  private:
    Model model_;
    Data data_;
    std::vector<pinocchio::ConstraintModel> models_;
    std::vector<pinocchio::ConstraintData> datas_;
    std::unique_ptr<pinocchio::ConstraintCholeskyDecomposition> cholesky_;
    pinocchio::ADMMConstraintSolver solver_;
    pinocchio::ADMMSolverSettings settings_;
    pinocchio::ADMMSolverResult result_;
    std::vector<int> group_joint_, group_start_, group_size_;
    Matrix positions_;                // P × 4
    std::vector<Matrix4> placements_; // per group, at the step's start
    Matrix local_;                    // P × 4 homogeneous
    double tolerance_, damping_, slip_speed_, loaded_tolerances_;
    Data landmark_data_;
    Matrix foot_of_point_, sole_of_group_;
    std::vector<int> landmark_frames_;
  };

  /// bipedctl.plant.ideal.IdealPlant.step: RK4 of Pinocchio's constraintDynamics with the
  /// held feet (RigidConstraintModel, LOCAL_WORLD_ALIGNED, Baumgarte), or aba with none.
  class IdealStepper
  {
  public:
    /// ``proximal``: (absolute accuracy, relative accuracy, μ, iterations) of the
    /// constraint solve (ideal.py's _PROXIMAL).
    IdealStepper(
      const std::string & model_text,
      double absolute_accuracy,
      double relative_accuracy,
      double mu,
      int max_iterations);

    /// Hold these feet: per foot (6D or 3D, the frame's parent joint and placement, the
    /// anchor); ``force_map`` (2P × Σ rows) and ``moment_map`` (2 × Σ rows) read λ.
    void hold(
      const std::vector<bool> & flat,
      const std::vector<int> & joints,
      const std::vector<Matrix4> & placements,
      const std::vector<Matrix4> & anchors,
      double kp_per_s2,
      double kd_per_s,
      const Matrix & force_map,
      const Matrix & moment_map);

    std::pair<Vector, Vector> step(
      const Eigen::Ref<const Vector> & q,
      const Eigen::Ref<const Vector> & v,
      const Eigen::Ref<const Vector> & tau,
      double dt_s);

    Matrix point_forces;  // P × 2 at the step's start [N]
    Vector foot_moments;  // (left, right), of λ at the last RK4 stage [N·m]

    /// The model's configuration and velocity sizes (for the bindings' shape checks).
    Eigen::Index nq() const { return model_.nq; }
    Eigen::Index nv() const { return model_.nv; }

  private:
    const Vector & acceleration(const Vector & q, const Vector & v, const Vector & tau);
    Model model_;
    Data data_;
    std::vector<pinocchio::RigidConstraintModel> models_;
    std::vector<pinocchio::RigidConstraintData> datas_;
    pinocchio::ProximalSettings proximal_;
    Matrix force_map_, moment_map_;
    long points_;
  };

  /// The reduced model of bipedctl.model.coordinates.StanceCoordinates: evaluate and
  /// center_of_mass on the stance-rooted model, q_r = L θ − L c, v_r = L θ̇.
  class RootedModel
  {
  public:
    RootedModel(
      const std::string & model_text,
      const Matrix & to_rooted,
      const Vector & rooted_offset,
      int swing_foot_frame);

    struct Reduced
    {
      Matrix D;
      Vector h;
      Vector swing_foot_position;
      Matrix swing_foot_jacobian;
      Vector swing_foot_drift;
    };
    struct CenterOfMass
    {
      Vector position;
      Matrix jacobian;
      Vector drift;
    };

    Reduced evaluate(const Eigen::Ref<const Vector> & theta, const Eigen::Ref<const Vector> & dtheta);
    CenterOfMass center_of_mass(
      const Eigen::Ref<const Vector> & theta, const Eigen::Ref<const Vector> & dtheta);

    /// The paper coordinates' count, θ's size (for the bindings' shape checks).
    Eigen::Index coordinates() const { return L_.cols(); }

  private:
    Model model_;
    Data data_, com_data_;
    Matrix L_, LT_;
    Vector offset_;
    int foot_;
  };
} // namespace bipedctl
