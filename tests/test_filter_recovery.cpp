// Numerical failure is an event (docs/algorithm.md §6): a failing downdate is reported with its row
// and recovered in the central form, in lockstep; and results do not depend on the OpenMP
// thread count.
#include <gtest/gtest.h>
#include <omp.h>

#include "tests/support/filter_test_scenes.hpp"

namespace srslam {
namespace {

using namespace filter_test;

// ---------------------------------------------------------------------------------------------
// 4. A failing downdate is reported and recovered, not crashed (§8)

// First k whose leading (k+1)×(k+1) block of P is not positive definite, or −1.
Eigen::Index first_indefinite_leading_block(const Eigen::MatrixXd& P) {
  for (Eigen::Index k = 0; k < P.rows(); ++k) {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(P.topLeftCorner(k + 1, k + 1), Eigen::EigenvaluesOnly);
    if (!(es.eigenvalues()(0) > 0.0)) return k;
  }
  return -1;
}

TEST(DowndateFailure, FactorRoutinesReportTheFailingRow) {
  std::mt19937_64 rng(61);
  const Eigen::Index n = 14;
  const Eigen::MatrixXd S0 = random_upper_factor(rng, Eigen::VectorXd::Constant(n, 1.0), 0.7);
  const Eigen::MatrixXd P = S0.transpose() * S0;
  std::normal_distribution<double> g(0.0, 1.0);
  for (const Eigen::Index k : {Eigen::Index(0), Eigen::Index(5), Eigen::Index(13)}) {
    SCOPED_TRACE(k);
    // v = Sᵀu with ‖u_{0..j}‖ < 1 for j < k and ‖u_{0..k}‖ > 1: P − vvᵀ fails first at k.
    Eigen::VectorXd u = Eigen::VectorXd::Zero(n);
    for (Eigen::Index i = 0; i < k; ++i) u(i) = g(rng);
    if (k > 0) u.head(k) *= 0.6 / u.head(k).norm();
    u(k) = 1.1;
    for (Eigen::Index i = k + 1; i < n; ++i) u(i) = g(rng);
    const Eigen::VectorXd v = S0.transpose() * u;
    const Eigen::MatrixXd Pd = P - v * v.transpose();
    ASSERT_EQ(first_indefinite_leading_block(Pd), k);

    Eigen::MatrixXd S = S0;
    Eigen::VectorXd work = v;
    const FactorStatus s1 = downdate_rank1(S, work);
    EXPECT_FALSE(s1.ok);
    EXPECT_EQ(s1.failed_index, k);

    S = S0;
    work = v / 2.0;  // weight 4: the weight is applied once, as √4 on v
    const FactorStatus s2 = update_weighted_rank1(S, work, -4.0);
    EXPECT_FALSE(s2.ok);
    EXPECT_EQ(s2.failed_index, k);

    // The same downdate as U = SᵀA, A = u: blocked and sequential rank-M forms.
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, 3);
    A.col(0) = u;
    for (Eigen::Index i = 0; i < n; ++i) A(i, 1) = 0.05 * g(rng), A(i, 2) = 0.05 * g(rng);
    const Eigen::MatrixXd T = Eigen::MatrixXd::Identity(n, n) - A * A.transpose();
    const Eigen::Index expected = first_indefinite_leading_block(T);
    ASSERT_GE(expected, 0);
    S = S0;
    const FactorStatus s3 = downdate_rank_m_blocked(S, A, 4);
    EXPECT_FALSE(s3.ok);
    EXPECT_EQ(s3.failed_index, expected);
    EXPECT_TRUE(bit_identical(S, S0));  // documented: left untouched on failure
    S = S0;
    const FactorStatus s4 = downdate_rank_m_sequential(S, S0.transpose() * A);
    EXPECT_FALSE(s4.ok);
    EXPECT_GE(s4.failed_index, 0);
    EXPECT_LT(s4.failed_index, n);
  }
  // A downdate that just stays definite succeeds, and gives the right covariance.
  Eigen::VectorXd u = Eigen::VectorXd::Zero(n);
  for (Eigen::Index i = 0; i < n; ++i) u(i) = g(rng);
  u *= 0.99 / u.norm();
  Eigen::MatrixXd S = S0;
  Eigen::VectorXd v = S0.transpose() * u;
  const Eigen::MatrixXd Pd = P - v * v.transpose();
  ASSERT_TRUE(downdate_rank1(S, v).ok);
  EXPECT_LE(rel(S.transpose() * S, Pd), 1e-11);
}

// A map of 60 points at its first update, all measured with little pixel noise, and a depth
// uncertainty σ/z of 0.1–0.3: the paper's weights (W0 = 1 − N/3 = −63) give an innovation
// covariance or posterior that is indefinite (§2), so the SRUKF's downdate must fail and the
// step be redone in the central form. The parameters are searched deterministically.
struct FailureCase {
  double depth_ratio = 0, sigma_px = 0;
  size_t measured = 0;
};

TEST(DowndateFailure, FilterRecoversInTheCentralFormAndStaysInLockstep) {
  const PinholeRadTanCamera camera(synthetic_camera(false));
  const size_t points = 60;
  FailureCase found;
  bool have = false;
  std::string what;
  int tried = 0;
  const auto setup = [&](const FailureCase& fc, Scene* sc, Eigen::MatrixXd* P0, Eigen::VectorXd* z) {
    std::mt19937_64 rng(62);
    *sc = make_scene(rng, points, 3.0, 8.0, 0.0);
    const Eigen::Index c = sc->state.layout.camera_offset();
    *P0 = Eigen::MatrixXd::Zero(sc->N(), sc->N());
    for (size_t k = 0; k < points; ++k) {
      // The prior of a freshly initialised point: σ ∝ depth along every axis.
      const Eigen::Index o = 3 * static_cast<Eigen::Index>(k);
      const double depth = (sc->truth[k] - sc->state.x.segment<3>(c + kCamPos)).norm();
      P0->block<3, 3>(o, o) = std::pow(fc.depth_ratio * depth, 2) * Eigen::Matrix3d::Identity();
    }
    const double cam[4] = {1e-3, 1e-3, 0.05, 0.05};
    for (int b = 0; b < 4; ++b) P0->block<3, 3>(c + 3 * b, c + 3 * b) = cam[b] * cam[b] * Eigen::Matrix3d::Identity();
    *z = measure(camera, *sc, all_of(fc.measured), fc.sigma_px, rng);
  };
  for (const double ratio : {0.1, 0.2, 0.3}) {
    for (const double px : {1.0, 0.1, 0.01}) {
      for (const size_t measured : {size_t(10), size_t(30), size_t(60)}) {
        const FailureCase fc{ratio, px, measured};
        Scene sc;
        Eigen::MatrixXd P0;
        Eigen::VectorXd z;
        setup(fc, &sc, &P0, &z);
        FilterOptions fo;
        fo.sigma_scheme = parse_sigma_scheme("paper");
        fo.sigma_pixel_px = px;
        SrukfFilter f(camera, fo);
        f.initialise(sc.state, P0);
        const PredictedMeasurements pm = f.predict_measurements(targets_of(all_of(measured)));
        ++tried;
        if (std::count(pm.predictable.begin(), pm.predictable.end(), true) != static_cast<long>(measured)) continue;
        const StepResult r = f.update(all_of(measured), z, StepForm::automatic);
        if (r.recovered && r.ok) {
          found = fc;
          have = true;
          what = r.what;
          break;
        }
      }
      if (have) break;
    }
    if (have) break;
  }
  ASSERT_TRUE(have) << "no configuration made the paper-weight downdate fail (" << tried << " tried)";
  std::printf("downdate failure found after %d configurations: depth σ/z %.2f, σ_px %.2f, %zu of %zu points "
              "measured (N = %zu): %s\n",
              tried, found.depth_ratio, found.sigma_px, found.measured, points, 3 * points + 12, what.c_str());

  Scene sc;
  Eigen::MatrixXd P0;
  Eigen::VectorXd z;
  setup(found, &sc, &P0, &z);
  FilterOptions fo;
  fo.sigma_scheme = parse_sigma_scheme("paper");
  fo.sigma_pixel_px = found.sigma_px;
  SrukfFilter automatic(camera, fo), central(camera, fo);
  UkfFilter ukf(camera, fo), ukf_alone(camera, fo);
  for (Filter* f : std::initializer_list<Filter*>{&automatic, &central, &ukf, &ukf_alone}) {
    f->initialise(sc.state, P0);
    const PredictedMeasurements pm = f->predict_measurements(targets_of(all_of(found.measured)));
    ASSERT_EQ(std::count(pm.predictable.begin(), pm.predictable.end(), true), static_cast<long>(found.measured));
  }
  const std::vector<size_t> chosen = all_of(found.measured);
  // The failure is the paper's form, not the factor algebra: the dense augmented-noise update of
  // the oracle in filter_test_scenes.hpp (paper weights, equal to the additive form) gives an indefinite posterior.
  const Posterior paper = augmented_update_oracle(camera, sc.state, automatic.factor(), chosen, z, found.sigma_px);
  const double paper_eig_ratio = min_eigenvalue_ratio(paper.P);
  EXPECT_LT(paper_eig_ratio, -1e-9);
  const StepResult ra = automatic.update(chosen, z, StepForm::automatic);
  EXPECT_TRUE(ra.ok) << ra.what;
  EXPECT_TRUE(ra.recovered);
  EXPECT_EQ(automatic.recoveries(), 1);
  EXPECT_FALSE(ra.what.empty());
  // The recovery is the central form: the same as asking for it.
  const StepResult rc = central.update(chosen, z, StepForm::central);
  EXPECT_TRUE(rc.ok && rc.recovered) << rc.what;
  const double auto_vs_central_mean = rel(automatic.mean(), central.mean());
  const double auto_vs_central_cov = rel(automatic.covariance(), central.covariance());
  EXPECT_LE(auto_vs_central_mean, 1e-12);
  EXPECT_LE(auto_vs_central_cov, 1e-12);
  // Semidefinite by construction.
  const double eig_ratio = min_eigenvalue_ratio(automatic.covariance());
  EXPECT_GE(eig_ratio, -1e-12);
  // The UKF as a lockstep follower takes the central form directly and agrees.
  const StepResult ru = ukf.update(chosen, z, StepForm::central);
  EXPECT_TRUE(ru.ok) << ru.what;
  const double ukf_mean = rel(ukf.mean() - sc.state.x, automatic.mean() - sc.state.x);
  const double ukf_cov = rel(ukf.covariance(), automatic.covariance());
  EXPECT_LE(ukf_mean, 1e-9);
  EXPECT_LE(ukf_cov, 1e-9);
  // On its own (automatic), the UKF meets the same indefiniteness and recovers the same way.
  const StepResult rua = ukf_alone.update(chosen, z, StepForm::automatic);
  EXPECT_TRUE(rua.ok) << rua.what;
  std::printf("paper-form posterior (dense oracle) λmin/λmax %.2e\n", paper_eig_ratio);
  std::printf("recovered: auto vs central mean %.2e cov %.2e (bit-identical: %s), λmin/λmax %.2e, "
              "ukf follower vs srukf: mean change %.2e cov %.2e; ukf automatic recovered: %s (%s)\n",
              auto_vs_central_mean, auto_vs_central_cov,
              bit_identical(automatic.covariance(), central.covariance()) && bit_identical(automatic.mean(), central.mean())
                  ? "yes"
                  : "no",
              eig_ratio, ukf_mean, ukf_cov, rua.recovered ? "yes" : "no", rua.what.c_str());
}

// ---------------------------------------------------------------------------------------------
// 5. Determinism with threads

struct RunResult {
  std::vector<Eigen::VectorXd> means;
  std::vector<Eigen::MatrixXd> covariances;
};

RunResult short_run(int threads) {
  omp_set_num_threads(threads);
  SyntheticOptions so;
  so.frames = 40;
  so.seed = 7;
  const Dataset data = simulate_scenario("tumble", so);
  const PinholeRadTanCamera camera(data.calibration);
  XyzMapOptions mo;
  mo.feature_count = 30;
  const ExperimentStart start = build_xyz_start(data, mo);
  FilterOptions fo;
  fo.sigma_pixel_px = 0.5;
  fo.update_block_rows = 16;
  RunResult out;
  for (const char* name : {"srukf", "srukf_dense", "ukf"}) {
    std::unique_ptr<Filter> f = make_filter(name, camera, fo);
    f->initialise(start.state, start.covariance);
    LockstepRunner runner({f.get()});
    for (long k = 1; k < so.frames; ++k) {
      const double dt = data.groundtruth[k].timestamp_s - data.groundtruth[k - 1].timestamp_s;
      step_frame(runner, dt, frame_measurements(data, k, start.state.layout, 12));
    }
    out.means.push_back(f->mean());
    out.covariances.push_back(f->covariance());
  }
  return out;
}

TEST(Determinism, ResultsDoNotDependOnTheThreadCount) {
  const int saved = omp_get_max_threads();
  const RunResult one = short_run(1), two = short_run(2), two_again = short_run(2);
  omp_set_num_threads(saved);
  for (size_t f = 0; f < one.means.size(); ++f) {
    SCOPED_TRACE(f);
    EXPECT_TRUE(bit_identical(two.means[f], two_again.means[f]));
    EXPECT_TRUE(bit_identical(two.covariances[f], two_again.covariances[f]));
    EXPECT_TRUE(bit_identical(one.means[f], two.means[f])) << "max diff " << max_abs(one.means[f] - two.means[f]);
    EXPECT_TRUE(bit_identical(one.covariances[f], two.covariances[f]))
        << "max diff " << max_abs(one.covariances[f] - two.covariances[f]);
  }
}

// A snapshot restores a filter bit for bit, whatever happened since: the lockstep runner
// relies on it to redo a step in every filter when only a follower needed the recovery.
TEST(Snapshots, RestoreUndoesStepsExactly) {
  std::mt19937_64 rng(11);
  const Scene sc = make_scene(rng, 8, 2.0, 6.0, 0.02);
  const PinholeRadTanCamera camera(synthetic_camera(false));
  const Eigen::VectorXd s = column_scales(sc.state.layout.map_dim(), 0.05, 1e-3, 1e-3, 0.05, 0.05);
  const Eigen::MatrixXd S = random_upper_factor(rng, s, 0.3);
  for (const std::string& name : filter_names()) {
    SCOPED_TRACE(name);
    std::unique_ptr<Filter> f = make_filter(name, camera, {});
    f->initialise(sc.state, S.transpose() * S);
    const std::unique_ptr<Filter> snap = f->clone();
    const Eigen::VectorXd x0 = f->mean();
    const Eigen::MatrixXd P0 = f->covariance();
    ASSERT_TRUE(f->predict(1.0 / 30).ok);
    f->predict_measurements(targets_of(all_of(8)));
    ASSERT_TRUE(f->update(all_of(8), measure(camera, sc, all_of(8), 0.5, rng)).ok);
    ASSERT_TRUE(f->delete_features({3}).ok);
    ASSERT_FALSE(bit_identical(f->mean(), x0));
    f->restore(*snap);
    EXPECT_TRUE(bit_identical(f->mean(), x0));
    EXPECT_TRUE(bit_identical(f->covariance(), P0));
    EXPECT_EQ(f->state().layout.entries.size(), 8u);
    EXPECT_EQ(f->recoveries(), snap->recoveries());
  }
}

}  // namespace
}  // namespace srslam
