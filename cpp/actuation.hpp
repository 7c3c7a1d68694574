// The actuation stage in C++: bipedctl.hybrid.stages.Actuation.actuate with the foot servo,
// the paper's maps (bipedctl.actuation.torque_maps) or the feasibility layer
// (bipedctl.actuation.feasibility_layer), and the motors' saturation.
#pragma once

#include <memory>
#include <vector>

#include "plants.hpp"

namespace bipedctl
{
  /// A phase's fixed structure of the feasibility layer (its Python ``_Plan``).
  struct LayerPlan
  {
    std::vector<int> free;
    Matrix coefficients;   // rows over each foot's stacked (F_x, F_z, M)
    Vector constants;
    Matrix moment_rows;    // per foot: its ankle's torque among the free ones
    Vector moment_offsets; // per foot: M's constant part
    Vector upper;          // the free actuators' limits
    Matrix bounds_C;       // (±I) over the free torques
    Vector bounds_b;
    bool ssp = true;
    int stance = 0;        // 0 left, 1 right
  };

  /// What one side's stance coordinates give the maps (StanceCoordinates and its plans).
  struct StanceMaps
  {
    Matrix B;                   // 5 × 6: Tθ = B u
    Matrix ssp_torque_map;      // 6 × 5: u = U Tθ in single support
    Vector ssp_swing_column;    // B's swing-ankle column
    int stance_ankle = 0, swing_ankle = 0;
    Matrix dsp_kkt;             // 7 × 7 with B_F B_Fᵀ top left (F: the paper's DSP actuators)
    Matrix dsp_torque_map;      // 6 × 5
    double moving_mass_kg = 0.0;
    std::shared_ptr<RootedModel> rooted;  // for the center of mass
  };

  /// The outcome of one sample's actuation.
  struct Actuated
  {
    Vector u_command, u;
    int status = 0;        // FeasibilityStatus (0 exact, 1 modified, 2 infeasible)
    int binding = -1;      // index into the plan's names; -1 for none
    double violation = 0.0;
    /// 0: done; 1: the Python path must answer (it raises, or handles a degenerate case).
    int defer = 0;
  };

  /// The Python reference's tolerances, handed over so that one definition serves both.
  struct ActuationTolerances
  {
    double feasible_slack;      // feasibility_layer.FEASIBLE_SLACK
    double infeasible_slack_N;  // feasibility_layer.INFEASIBLE_SLACK_N
    double rank;                // feasibility_layer.RANK_TOLERANCE
    double ankle;               // torque_maps.ANKLE_TOLERANCE
    double row_rank;            // torque_maps.ROW_RANK_TOLERANCE
  };

  class ActuationCore
  {
  public:
    ActuationCore(
      std::vector<StanceMaps> stances,  // left, right
      bool ankle_actuated,
      bool has_servo,
      const Matrix & servo_pitch_rows,  // 2 × nv
      const Vector & servo_kp,
      const Vector & servo_kd,
      const Vector & servo_weight,
      const std::vector<int> & servo_ankles,
      bool has_limits,
      const Vector & limits,
      bool has_layer,
      double effort_weight,
      double total_weight_N,
      const ActuationTolerances & tolerances);

    /// Register a feasibility-layer plan; returns its id.
    int add_plan(const LayerPlan & plan);

    Actuated actuate(
      bool ssp,
      int stance,
      int plan_id,  // -1 without the layer
      const Eigen::Ref<const Matrix> & D,
      const Eigen::Ref<const Vector> & h,
      const Eigen::Ref<const Matrix> & swing_foot_jacobian,
      const Eigen::Ref<const Vector> & swing_foot_drift,
      const Eigen::Ref<const Vector> & theta,
      const Eigen::Ref<const Vector> & dtheta,
      const Eigen::Ref<const Vector> & T_theta,
      const Eigen::Ref<const Vector> & q,
      const Eigen::Ref<const Vector> & v);

    /// For the bindings' checks: whether actuate takes a plan, the plans registered,
    /// whether the servo reads q and v, and their size.
    bool takes_plans() const { return has_layer_; }
    std::size_t plans() const { return plans_.size(); }
    bool reads_state() const { return has_servo_; }
    Eigen::Index state_size() const { return servo_pitch_rows_.cols(); }

  private:
    bool single_support(const StanceMaps & maps, const Vector & T, double swing_ankle, Vector & u) const;
    bool double_support(
      const Matrix & kkt_base,
      const Matrix & torque_map,
      const Matrix & J,
      const Vector & target,
      Vector & u) const;
    Actuated layer(
      const LayerPlan & plan,
      const StanceMaps & maps,
      const Matrix & D,
      const Vector & h,
      const Matrix & J,
      const Vector & drift,
      const Vector & theta,
      const Vector & dtheta,
      const Vector & T,
      const Vector & u_fixed);

    std::vector<StanceMaps> stances_;
    bool ankle_actuated_, has_servo_;
    Matrix servo_pitch_rows_;
    Vector servo_kp_, servo_kd_, servo_weight_;
    std::vector<int> servo_ankles_;
    bool has_limits_;
    Vector limits_;
    bool has_layer_;
    double effort_weight_, total_weight_N_;
    ActuationTolerances tolerances_;
    std::vector<LayerPlan> plans_;
    // Per plan and actuator count: the DSP allocation's KKT base and torque map for its free set.
    std::vector<Matrix> plan_kkt_, plan_torque_map_;
  };
} // namespace bipedctl
