// Every analytic Jacobian of the filter against central differences, with the orientation
// perturbed as the filter defines it (R · Exp(δθ)).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <functional>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "filter_test_support.hpp"
#include "fingertrack/filter/ekf_update.hpp"
#include "fingertrack/filter/measurement_models.hpp"
#include "fingertrack/filter/process_model.hpp"

namespace fingertrack {
namespace {

using I = StateIndex;
constexpr double kStep = 1e-6;

FilterState randomState(std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  FilterState x;
  x.position = testing::kWorkspaceCentre + 0.05 * Vec3(unit(rng), unit(rng), unit(rng));
  x.velocity = 0.3 * Vec3(unit(rng), unit(rng), unit(rng));
  x.acceleration = 3.0 * Vec3(unit(rng), unit(rng), unit(rng));
  x.orientation = Quat(Eigen::Vector4d(unit(rng), unit(rng), unit(rng), unit(rng)).normalized());
  x.angular_velocity = 4.0 * Vec3(unit(rng), unit(rng), unit(rng));
  x.alpha = degToRad(45.0) + degToRad(40.0) * unit(rng);
  x.beta = degToRad(30.0) + degToRad(25.0) * unit(rng);
  x.alpha_rate = 5.0 * unit(rng);
  x.beta_rate = 5.0 * unit(rng);
  return x;
}

StateVector unitDelta(int index, double step) {
  StateVector delta = StateVector::Zero();
  delta(index) = step;
  return delta;
}

/// Central differences of a measurement function of the state, column by error-state index.
template <int Rows>
Eigen::Matrix<double, Rows, kStateDim> numericJacobian(
    const std::function<Eigen::Matrix<double, Rows, 1>(const FilterState&)>& h, const FilterState& x) {
  Eigen::Matrix<double, Rows, kStateDim> J;
  for (int j = 0; j < kStateDim; ++j) {
    J.col(j) = (h(boxplus(x, unitDelta(j, kStep))) - h(boxplus(x, unitDelta(j, -kStep)))) / (2 * kStep);
  }
  return J;
}

template <typename A, typename B>
double relativeError(const A& analytic, const B& numeric) {
  return (analytic - numeric).norm() / std::max(1.0, numeric.norm());
}

TEST(So3, ExpLogRoundTripAndRightJacobian) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    const Vec3 phi = 2.5 * Vec3(unit(rng), unit(rng), unit(rng)).normalized() * std::abs(unit(rng));
    EXPECT_LT((so3::log(so3::exp(phi)) - phi).norm(), 1e-12);
    // Exp(φ + δ) = Exp(φ) Exp(Jr δ): differentiate Log(Exp(φ)ᵀ Exp(φ + δ)) numerically.
    Mat3 numeric;
    for (int j = 0; j < 3; ++j) {
      const Vec3 d = Vec3::Unit(j) * kStep;
      numeric.col(j) = (so3::log(so3::exp(phi).transpose() * so3::exp(phi + d)) -
                        so3::log(so3::exp(phi).transpose() * so3::exp(phi - d))) / (2 * kStep);
    }
    EXPECT_LT(relativeError(so3::rightJacobian(phi), numeric), 1e-7) << "trial " << trial;
  }
  EXPECT_LT((so3::rightJacobian(Vec3(1e-7, 0, 0)) - Mat3::Identity()).norm(), 1e-6);
}

TEST(FilterState, BoxMinusInvertsBoxPlus) {
  std::mt19937 rng(2);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (int trial = 0; trial < 20; ++trial) {
    const FilterState x = randomState(rng);
    StateVector delta;
    for (int j = 0; j < kStateDim; ++j) delta(j) = noise(rng);
    EXPECT_LT((boxminus(boxplus(x, delta), x) - delta).norm(), 1e-12);
  }
}

TEST(ProcessModel, JacobianMatchesNumericDifferences) {
  std::mt19937 rng(3);
  for (const JointModel joints : {JointModel::kConstantRate, JointModel::kRandomWalk}) {
    for (const double dt : {1.0 / 120.0, 0.05, 0.2}) {
      for (int trial = 0; trial < 10; ++trial) {
        const FilterState x = randomState(rng);
        const FilterState fx = propagateState(x, dt, joints);
        StateMatrix numeric;
        for (int j = 0; j < kStateDim; ++j) {
          numeric.col(j) = (boxminus(propagateState(boxplus(x, unitDelta(j, kStep)), dt, joints), fx) -
                            boxminus(propagateState(boxplus(x, unitDelta(j, -kStep)), dt, joints), fx)) /
                           (2 * kStep);
        }
        StateMatrix F;
        processJacobian(x, dt, joints, F);
        EXPECT_LT(relativeError(F, numeric), 1e-7) << "dt " << dt << " trial " << trial;
      }
    }
  }
}

TEST(ProcessModel, NoiseIsTheIntegralOfTheWhiteJerkThroughTheKinematics) {
  // Q_pva = q ∫₀^dt Φ(τ) g gᵀ Φ(τ)ᵀ dτ with g the jerk input, by Simpson's rule.
  ProcessModelOptions options;
  const double dt = 0.02;
  StateMatrix Q;
  processNoise(options, dt, Q);
  const int steps = 2000;
  Mat3 integral = Mat3::Zero();
  for (int k = 0; k <= steps; ++k) {
    const double tau = dt * k / steps;
    const Vec3 column(tau * tau / 2, tau, 1.0);
    const double weight = (k == 0 || k == steps) ? 1.0 : (k % 2 ? 4.0 : 2.0);
    integral += weight * column * column.transpose();
  }
  integral *= options.jerk_noise * options.jerk_noise * dt / (3.0 * steps);
  Mat3 per_axis;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) per_axis(r, c) = Q(I::kPosition + 3 * r, I::kPosition + 3 * c);
  }
  EXPECT_LT(relativeError(per_axis / integral.norm(), integral / integral.norm()), 1e-9);
  EXPECT_LT((Q - Q.transpose()).norm(), 1e-15 * Q.norm());
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<StateMatrix>(Q).eigenvalues().minCoeff(), -1e-18);
}

TEST(MarkerModel, PredictionIsTheGloveKinematicsAndJacobianMatchesNumericDifferences) {
  const GloveModel glove;
  std::mt19937 rng(4);
  for (int trial = 0; trial < 20; ++trial) {
    const FilterState x = randomState(rng);
    const auto predictions = predictMarkers(glove, x);
    const MarkerSet expected = markerPositions(glove, chainPose(x));
    for (int m = 0; m < kMarkerCount; ++m) {
      const auto& prediction = predictions[static_cast<size_t>(m)];
      EXPECT_LT((prediction.z - expected[static_cast<size_t>(m)]).norm(), 1e-15);
      const auto numeric = numericJacobian<3>(
          [&](const FilterState& s) { return Vec3(markerPositions(glove, chainPose(s))[static_cast<size_t>(m)]); }, x);
      EXPECT_LT(relativeError(prediction.H, numeric), 1e-7) << "marker " << m;
    }
  }
}

TEST(MarkerModel, TipJacobianMatchesNumericDifferences) {
  const GloveModel glove;
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    const FilterState x = randomState(rng);
    const PointPrediction tip = predictTipPosition(glove, x);
    EXPECT_LT((tip.z - tipPose(glove, chainPose(x)).translation()).norm(), 1e-15);
    const auto numeric = numericJacobian<3>(
        [&](const FilterState& s) { return Vec3(tipPose(glove, chainPose(s)).translation()); }, x);
    EXPECT_LT(relativeError(tip.H, numeric), 1e-7);
  }
}

TEST(ImageModel, PixelJacobianMatchesNumericDifferences) {
  const GloveModel glove;
  Rig rig = testing::stereoRig();
  CameraIntrinsics distorted;
  distorted.distortion = {-0.12, 0.03, 0.001, -0.0005, 0.0};
  rig.camera(1).model = CameraModel(distorted);
  std::mt19937 rng(6);
  int checked = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const FilterState x = randomState(rng);
    const auto markers = predictMarkers(glove, x);
    for (CameraIndex camera = 0; camera < rig.cameraCount(); ++camera) {
      for (int m = 0; m < kMarkerCount; ++m) {
        const auto pixel = predictPixel(rig, camera, markers[static_cast<size_t>(m)]);
        ASSERT_TRUE(pixel);
        const auto project = [&](const FilterState& s) {
          return Vec2(*rig.project(camera, markerPositions(glove, chainPose(s))[static_cast<size_t>(m)]));
        };
        EXPECT_LT((pixel->z - project(x)).norm(), 1e-9);
        // Pixels are ~1000 × metres: compare relative to the Jacobian's size.
        const auto numeric = numericJacobian<2>(project, x);
        EXPECT_LT((pixel->H - numeric).norm() / numeric.norm(), 1e-6);
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 20 * 2 * kMarkerCount);
  // Behind a camera and outside the rig there is no prediction.
  PointPrediction behind;
  behind.z = rig.camera(0).T_world_cam * Vec3(0, 0, -0.5);
  EXPECT_FALSE(predictPixel(rig, 0, behind));
  EXPECT_FALSE(predictPixel(rig, 2, predictMarkers(glove, randomState(rng))[0]));
  EXPECT_FALSE(predictPixel(rig, -1, predictMarkers(glove, randomState(rng))[0]));
}

TEST(ConstraintModel, JacobianMatchesNumericDifferences) {
  std::mt19937 rng(7);
  const FilterState x = randomState(rng);
  const ScalarPrediction prediction = predictJointConstraint(x, 2.0 / 3.0);
  EXPECT_NEAR(prediction.z(0), x.beta - 2.0 / 3.0 * x.alpha, 1e-15);
  const auto numeric = numericJacobian<1>(
      [](const FilterState& s) { return Eigen::Matrix<double, 1, 1>(s.beta - 2.0 / 3.0 * s.alpha); }, x);
  EXPECT_LT(relativeError(prediction.H, numeric), 1e-8);
}

TEST(ChiSquare, QuantilesMatchTables) {
  // Reference values from standard chi-square tables.
  EXPECT_NEAR(chiSquareQuantile(0.95, 1), 3.841459, 1e-5);
  EXPECT_NEAR(chiSquareQuantile(0.95, 3), 7.814728, 1e-5);
  EXPECT_NEAR(chiSquareQuantile(0.99, 2), 9.210340, 1e-5);
  EXPECT_NEAR(chiSquareQuantile(0.999, 3), 16.266236, 1e-5);
  // Many degrees of freedom: the Wilson–Hilferty approximation is accurate to ~0.01 there.
  const auto wilson_hilferty = [](double z, double k) {
    const double c = 2.0 / (9.0 * k);
    return k * std::pow(1.0 - c + z * std::sqrt(c), 3);
  };
  EXPECT_NEAR(chiSquareQuantile(0.025, 150), wilson_hilferty(-1.959964, 150), 0.03);
  EXPECT_NEAR(chiSquareQuantile(0.975, 150), wilson_hilferty(1.959964, 150), 0.03);
}

TEST(JosephUpdate, MatchesTheTextbookUpdateAndGates) {
  std::mt19937 rng(8);
  std::normal_distribution<double> noise(0.0, 1.0);
  StateMatrix A;
  for (int r = 0; r < kStateDim; ++r) {
    for (int c = 0; c < kStateDim; ++c) A(r, c) = noise(rng);
  }
  const StateMatrix P0 = A * A.transpose() + StateMatrix::Identity();
  MeasurementJacobian H(5, kStateDim);
  MeasurementVector r(5);
  MeasurementCovariance R = MeasurementCovariance::Identity(5, 5) * 0.5;
  for (int i = 0; i < 5; ++i) {
    r(i) = noise(rng);
    for (int j = 0; j < kStateDim; ++j) H(i, j) = noise(rng);
  }
  StateMatrix P = P0;
  StateVector correction = StateVector::Zero();
  const UpdateOutcome outcome = josephUpdate(P, H, r, R, 1e9, correction);
  ASSERT_TRUE(outcome.accepted);
  const Eigen::MatrixXd S = H * P0 * H.transpose() + R;
  const Eigen::MatrixXd K = P0 * H.transpose() * S.inverse();
  const Eigen::MatrixXd expected = (StateMatrix::Identity() - K * H) * P0;
  EXPECT_LT((P - expected).norm() / expected.norm(), 1e-9);
  EXPECT_LT((correction - K * r).norm() / (K * r).norm(), 1e-9);
  EXPECT_NEAR(outcome.chi_square, r.dot(S.inverse() * r), 1e-9 * outcome.chi_square);
  EXPECT_EQ(P, P.transpose());

  StateMatrix untouched = P0;
  StateVector no_correction = StateVector::Zero();
  EXPECT_FALSE(josephUpdate(untouched, H, r, R, 0.5 * outcome.chi_square, no_correction).accepted);
  EXPECT_EQ(untouched, P0);
  EXPECT_EQ(no_correction, StateVector::Zero());
}


StateMatrix randomCovariance(std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, 1.0);
  StateMatrix A;
  for (int r = 0; r < kStateDim; ++r) {
    for (int c = 0; c < kStateDim; ++c) A(r, c) = noise(rng);
  }
  const StateMatrix P = A * A.transpose() + StateMatrix::Identity();
  return 0.5 * (P + P.transpose());
}

bool observed(int column) {
  return std::find(kObservedStates.begin(), kObservedStates.end(), column) != kObservedStates.end();
}

template <int Rows>
double largestOutsideTheObservedStates(const Eigen::Matrix<double, Rows, kStateDim>& H) {
  double largest = 0.0;
  for (int j = 0; j < kStateDim; ++j) {
    if (!observed(j)) largest = std::max(largest, H.col(j).cwiseAbs().maxCoeff());
  }
  return largest;
}

TEST(MeasurementModels, DependOnlyOnTheObservedStates) {
  // The update works on the kObservedStates columns only; the models, analytic and numeric,
  // must not depend on anything else.
  const GloveModel glove;
  const Rig rig = testing::stereoRig();
  std::mt19937 rng(9);
  for (int trial = 0; trial < 10; ++trial) {
    const FilterState x = randomState(rng);
    const auto markers = predictMarkers(glove, x);
    for (int m = 0; m < kMarkerCount; ++m) {
      const auto position = [&](const FilterState& s) {
        return Vec3(markerPositions(glove, chainPose(s))[static_cast<size_t>(m)]);
      };
      EXPECT_EQ(largestOutsideTheObservedStates<3>(numericJacobian<3>(position, x)), 0.0);
      EXPECT_EQ(largestOutsideTheObservedStates<3>(markers[static_cast<size_t>(m)].H), 0.0);
      for (CameraIndex camera = 0; camera < rig.cameraCount(); ++camera) {
        const auto pixel = predictPixel(rig, camera, markers[static_cast<size_t>(m)]);
        ASSERT_TRUE(pixel);
        EXPECT_EQ(largestOutsideTheObservedStates<2>(pixel->H), 0.0);
      }
    }
    EXPECT_EQ(largestOutsideTheObservedStates<3>(predictTipPosition(glove, x).H), 0.0);
    EXPECT_EQ(largestOutsideTheObservedStates<1>(predictJointConstraint(x, 2.0 / 3.0).H), 0.0);
  }
}

TEST(ProcessModel, BlockPropagationEqualsTheDenseProduct) {
  std::mt19937 rng(10);
  ProcessModelOptions options;
  for (const JointModel joints : {JointModel::kConstantRate, JointModel::kRandomWalk}) {
    options.joint_model = joints;
    for (const double dt : {1.0 / 120.0, 0.05, 0.2}) {
      const FilterState x = randomState(rng);
      const StateMatrix P0 = randomCovariance(rng);
      StateMatrix F, Q;
      processJacobian(x, dt, joints, F);
      processNoise(options, dt, Q);
      const StateMatrix expected = F * P0 * F.transpose() + Q;
      StateMatrix P = P0;
      propagateCovariance(processTransition(x, dt, joints), processNoiseBlocks(options, dt), P);
      EXPECT_LT((P - expected).norm() / expected.norm(), 1e-13) << "dt " << dt;
      EXPECT_EQ(P, P.transpose());
    }
  }
}

/// Appends Rows random rows (zero outside kObservedStates) to the group and to its dense copy.
template <int Rows>
void addRandomRows(std::mt19937& rng, ObservedGroup& group, MeasurementJacobian& H,
                   MeasurementVector& r, MeasurementCovariance& R) {
  std::normal_distribution<double> noise(0.0, 1.0);
  Eigen::Matrix<double, Rows, kStateDim> H_rows = Eigen::Matrix<double, Rows, kStateDim>::Zero();
  Eigen::Matrix<double, Rows, 1> r_rows;
  for (int i = 0; i < Rows; ++i) {
    r_rows(i) = noise(rng);
    for (const int j : kObservedStates) H_rows(i, j) = noise(rng);
  }
  const double variance = 0.1 + std::abs(noise(rng));
  const int first = group.rows;
  ASSERT_TRUE(group.add(H_rows, r_rows, variance));
  for (int i = 0; i < Rows; ++i) {
    for (int j = 0; j < kStateDim; ++j) H(first + i, j) = H_rows(i, j);
    r(first + i) = r_rows(i);
    R(first + i, first + i) = variance;
  }
}

TEST(JosephUpdate, ObservedGroupMatchesTheDenseUpdate) {
  std::mt19937 rng(11);
  // 12 rows fill the group; the others leave padding rows (H = 0, r = 0, σ² = 1) that must
  // change nothing.
  for (const int point_rows : {4 * 3, 3 + 2, 2, 1}) {
    const StateMatrix P0 = randomCovariance(rng);
    ObservedGroup group;
    MeasurementJacobian H = MeasurementJacobian::Zero(point_rows, kStateDim);
    MeasurementVector r(point_rows);
    MeasurementCovariance R = MeasurementCovariance::Zero(point_rows, point_rows);
    if (point_rows == 12) {
      for (int k = 0; k < 4; ++k) addRandomRows<3>(rng, group, H, r, R);
    } else if (point_rows == 5) {
      addRandomRows<3>(rng, group, H, r, R);
      addRandomRows<2>(rng, group, H, r, R);
    } else if (point_rows == 2) {
      addRandomRows<2>(rng, group, H, r, R);
    } else {
      addRandomRows<1>(rng, group, H, r, R);
    }
    ASSERT_EQ(group.rows, point_rows);

    StateMatrix P_dense = P0, P = P0;
    StateVector correction_dense = StateVector::Zero(), correction = StateVector::Zero();
    const UpdateOutcome dense = josephUpdate(P_dense, H, r, R, 1e9, correction_dense);
    const UpdateOutcome outcome = josephUpdate(P, group, 1e9, correction);
    ASSERT_TRUE(dense.accepted);
    ASSERT_TRUE(outcome.accepted);
    EXPECT_LT((P - P_dense).norm() / P_dense.norm(), 1e-12);
    EXPECT_LT((correction - correction_dense).norm() / correction_dense.norm(), 1e-12);
    EXPECT_NEAR(outcome.chi_square, dense.chi_square, 1e-12 * dense.chi_square);
    EXPECT_EQ(P, P.transpose());

    StateMatrix untouched = P0;
    StateVector no_correction = StateVector::Zero();
    EXPECT_FALSE(josephUpdate(untouched, group, 0.5 * outcome.chi_square, no_correction).accepted);
    EXPECT_EQ(untouched, P0);
    EXPECT_EQ(no_correction, StateVector::Zero());
  }
}

TEST(JosephUpdate, ReportedCovarianceTakesTheSameGainInJosephForm) {
  std::mt19937 rng(12);
  std::normal_distribution<double> noise(0.0, 1.0);
  const StateMatrix P0 = randomCovariance(rng);
  const StateMatrix A0 = randomCovariance(rng);
  constexpr int kRows = 6;
  ObservedGroup group;
  MeasurementJacobian H = MeasurementJacobian::Zero(kRows, kStateDim);
  MeasurementVector r(kRows);
  MeasurementCovariance R = MeasurementCovariance::Zero(kRows, kRows);
  MeasurementCovariance R_actual = MeasurementCovariance::Zero(kRows, kRows);
  for (int block = 0; block < 2; ++block) {
    Eigen::Matrix<double, 3, kStateDim> H_rows = Eigen::Matrix<double, 3, kStateDim>::Zero();
    Vec3 r_rows;
    for (int i = 0; i < 3; ++i) {
      r_rows(i) = noise(rng);
      for (const int j : kObservedStates) H_rows(i, j) = noise(rng);
    }
    const double variance = 0.5 + std::abs(noise(rng));
    const double actual = 0.05 * variance;
    ASSERT_TRUE(group.add(H_rows, r_rows, variance, actual));
    for (int i = 0; i < 3; ++i) {
      H.row(3 * block + i) = H_rows.row(i);
      r(3 * block + i) = r_rows(i);
      R(3 * block + i, 3 * block + i) = variance;
      R_actual(3 * block + i, 3 * block + i) = actual;
    }
  }
  StateMatrix P = P0, A = A0;
  StateVector correction = StateVector::Zero();
  ASSERT_TRUE(josephUpdate(P, group, 1e9, correction, &A).accepted);

  // The gain comes from P (the design); A only receives it.
  const MeasurementCovariance S = H * P0 * H.transpose() + R;
  const Eigen::Matrix<double, kStateDim, Eigen::Dynamic> K = P0 * H.transpose() * S.inverse();
  const StateMatrix I_KH = StateMatrix::Identity() - K * H;
  const StateMatrix A_expected = I_KH * A0 * I_KH.transpose() + K * R_actual * K.transpose();
  const StateMatrix P_expected = I_KH * P0 * I_KH.transpose() + K * R * K.transpose();
  EXPECT_LT((A - A_expected).norm() / A_expected.norm(), 1e-10);
  EXPECT_LT((P - P_expected).norm() / P_expected.norm(), 1e-10);
  EXPECT_LT((correction - K * r).norm() / correction.norm(), 1e-10);
  EXPECT_EQ(A, A.transpose());
  // With the actual noise equal to the design's and A = P, both stay the same matrix.
  ObservedGroup same = group;
  same.reported_variance = same.variance;
  StateMatrix P_same = P0, A_same = P0;
  ASSERT_TRUE(josephUpdate(P_same, same, 1e9, correction, &A_same).accepted);
  EXPECT_LT((A_same - P_same).norm() / P_same.norm(), 1e-12);
}

TEST(JosephUpdate, PositiveDefiniteAgreesWithEigensAndRejectsNaN) {
  std::mt19937 rng(12);
  for (int trial = 0; trial < 20; ++trial) {
    const StateMatrix P = randomCovariance(rng);
    EXPECT_TRUE(positiveDefinite(P));
    // Shift the spectrum so that the smallest eigenvalue lands just below or above zero.
    const double smallest = Eigen::SelfAdjointEigenSolver<StateMatrix>(P).eigenvalues().minCoeff();
    for (const double margin : {-1e-6, 1e-6}) {
      const StateMatrix shifted = P - (smallest - margin) * StateMatrix::Identity();
      EXPECT_EQ(positiveDefinite(shifted), margin > 0.0) << "trial " << trial << " margin " << margin;
      EXPECT_EQ(positiveDefinite(shifted), Eigen::LLT<StateMatrix>(shifted).info() == Eigen::Success);
    }
    StateMatrix poisoned = P;
    poisoned(17, 3) = poisoned(3, 17) = std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(positiveDefinite(poisoned));
  }
}

}  // namespace
}  // namespace fingertrack
