#include "local/tracker.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "common/chi_squared.hpp"

namespace srslam {

namespace {

// Lower rank = preferred reference: the structured SRUKF takes the decisions while it is
// going, then the next filter that is.
int reference_rank(const std::string& name) {
  if (name == "srukf") return 0;
  if (name == "srukf_dense") return 1;
  if (name == "ukf") return 2;
  return 3;
}

}  // namespace

Tracker::Tracker(std::vector<Filter*> filters, const TrackerOptions& options, int image_width, int image_height,
                 std::vector<KnownPoint> known_points)
    : filters_(std::move(filters)),
      options_(options),
      width_(image_width),
      height_(image_height),
      known_(std::move(known_points)),
      manager_(options.map, image_width, image_height),
      gate_(chi_squared_quantile(options.gate_probability, 2.0)) {
  const size_t F = filters_.size();
  order_.resize(F);
  for (size_t f = 0; f < F; ++f) order_[f] = f;
  std::stable_sort(order_.begin(), order_.end(), [&](size_t a, size_t b) {
    return reference_rank(filters_[a]->name()) < reference_rank(filters_[b]->name());
  });
  failed_.assign(F, false);
  failure_what_.assign(F, "");
  recoveries_.assign(F, 0);
}

std::vector<Filter*> Tracker::alive() const {
  std::vector<Filter*> a;
  for (size_t f : order_)
    if (!failed_[f]) a.push_back(filters_[f]);
  return a;
}

void Tracker::fail(size_t f, const std::string& why) {
  if (failed_[f]) return;
  failed_[f] = true;
  failure_what_[f] = "frame " + std::to_string(frame_) + ": " + why;
}

void Tracker::run(const LockstepOperation& op, bool refusable, bool* refused_out) {
  std::vector<size_t> who;
  for (size_t f : order_)
    if (!failed_[f]) who.push_back(f);
  if (who.empty()) return;
  std::vector<Filter*> ptrs;
  for (size_t f : who) ptrs.push_back(filters_[f]);
  LockstepRunner runner(ptrs);
  bool refused = false;
  const std::vector<StepResult> r = refusable ? runner.apply_or_undo(op, &refused) : runner.apply(op);
  realigned_ += runner.realigned_steps();
  if (refused_out) *refused_out = refused;
  if (refused) {
    ++refused_;
    return;
  }
  for (size_t k = 0; k < who.size(); ++k) {
    if (r[k].recovered) ++recoveries_[who[k]];
    if (!r[k].ok) fail(who[k], r[k].what);
  }
}

void Tracker::predict(double dt) {
  run([dt](Filter& f, StepForm form) { return f.predict(dt, form); }, false);
}

const PredictedMeasurements& Tracker::predict_targets(const FrameObservations& seen) {
  const std::vector<Filter*> who = alive();
  predicted_ = PredictedMeasurements();
  target_ids_.clear();
  if (who.empty()) return predicted_;
  const MapLayout& layout = who[0]->state().layout;
  std::vector<MeasurementTarget> targets;
  for (size_t k = 0; k < layout.entries.size(); ++k) {
    MeasurementTarget t;
    t.entry = k;
    targets.push_back(t);
    target_ids_.push_back(layout.entries[k].id);
  }
  feature_targets_ = targets.size();
  for (const KnownPoint& p : known_)
    if (seen.count(p.id)) {
      MeasurementTarget t;
      t.kind = MeasurementTarget::Kind::known_point;
      t.known_point = p.position;
      targets.push_back(t);
      target_ids_.push_back(p.id);
    }
  // A target is used only if every filter can predict it: one decision for all, and a
  // follower is never asked to update with a measurement its own estimate cannot project.
  for (size_t k = 0; k < who.size(); ++k) {
    PredictedMeasurements p = who[k]->predict_measurements(targets);
    if (k == 0) {
      predicted_ = std::move(p);
    } else {
      for (size_t t = 0; t < targets.size(); ++t) predicted_.predictable[t] = predicted_.predictable[t] && p.predictable[t];
    }
  }
  predicted_pixels_.assign(feature_targets_, Eigen::Vector2d::Constant(std::nan("")));
  for (size_t t = 0; t < feature_targets_; ++t)
    if (predicted_.predictable[t]) predicted_pixels_[t] = predicted_.mean.segment<2>(2 * static_cast<Eigen::Index>(t));
  return predicted_;
}

TrackerFrameReport Tracker::update(long frame, const FrameObservations& seen) {
  frame_ = frame;
  TrackerFrameReport rep;
  const auto in_image = [&](const Eigen::Vector2d& p) {
    return p.allFinite() && p.x() >= 0 && p.y() >= 0 && p.x() <= width_ - 1 && p.y() <= height_ - 1;
  };
  std::vector<size_t> chosen;
  std::vector<Eigen::Vector2d> z_chosen;
  for (size_t t = 0; t < target_ids_.size(); ++t) {
    if (!predicted_.predictable[t]) continue;
    const Eigen::Vector2d h = predicted_.mean.segment<2>(2 * static_cast<Eigen::Index>(t));
    const bool is_feature = t < feature_targets_;
    if (!in_image(h)) continue;
    if (is_feature) rep.matches.attempted.push_back(target_ids_[t]);
    const auto it = seen.find(target_ids_[t]);
    if (it == seen.end()) continue;
    const Eigen::Vector2d nu = it->second - h;
    if (!(nu.dot(predicted_.innovation_covariance[t].ldlt().solve(nu)) <= gate_)) {
      ++rep.gated_out;
      continue;
    }
    chosen.push_back(t);
    z_chosen.push_back(it->second);
    if (is_feature) rep.matches.matched.push_back(target_ids_[t]);
  }
  Eigen::VectorXd z(2 * static_cast<Eigen::Index>(chosen.size()));
  for (size_t k = 0; k < chosen.size(); ++k) z.segment<2>(2 * static_cast<Eigen::Index>(k)) = z_chosen[k];
  if (!chosen.empty()) run([&](Filter& f, StepForm form) { return f.update(chosen, z, form); }, false);
  manager_.record(frame, rep.matches);
  rep.measured = static_cast<long>(chosen.size());
  rep.tracked = rep.measured >= options_.min_matched_for_tracked && any_alive();
  return rep;
}

MapDecisions Tracker::manage(long frame, const std::vector<FeatureCandidate>& candidates) {
  frame_ = frame;
  MapDecisions applied;
  const std::vector<Filter*> who = alive();
  if (who.empty()) return applied;
  const Filter& ref = *who[0];
  // Predictions are of the layout before this frame's update, which does not change it.
  if (predicted_pixels_.size() != ref.state().layout.entries.size())
    predicted_pixels_.assign(ref.state().layout.entries.size(), Eigen::Vector2d::Constant(std::nan("")));
  const MapDecisions d = manager_.decide(frame, ref, predicted_pixels_, candidates);
  if (!d.delete_ids.empty()) {
    run(
        [&](Filter& f, StepForm) {
          StepResult r;
          const FeatureStatus st = f.delete_features(d.delete_ids);
          r.ok = st.ok;
          r.what = st.what;
          return r;
        },
        false);
    manager_.forget(d.delete_ids);
    applied.delete_ids = d.delete_ids;
  }
  for (long id : d.convert_ids) {
    bool refused = false;
    run(
        [id](Filter& f, StepForm form) {
          return feature_step([&](bool central) { return f.convert_to_xyz(id, central); }, form);
        },
        true, &refused);
    if (!refused) applied.convert_ids.push_back(id);
  }
  if (!d.add.empty()) {
    bool refused = false;
    run(
        [&](Filter& f, StepForm form) {
          return feature_step([&](bool central) { return f.add_inverse_depth_features(d.add, central); }, form);
        },
        true, &refused);
    if (!refused) applied.add = d.add;
  }
  // The layout changed: predictions of the old one must not be reused.
  predicted_pixels_.clear();
  return applied;
}

}  // namespace srslam
